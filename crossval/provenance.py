"""Provenance of a run: package versions, git commit, and a fingerprint of the source code.

All three go into ``run.json``; the versions and the fingerprint also into the cache keys
(``crossval.cache``), so that a result computed by other code is never reused.
"""

from __future__ import annotations

import hashlib
import platform
import subprocess
from pathlib import Path

#: packages whose versions go into run.json and the cache keys, besides each engine's own
#: distribution (``Engine.distribution``, added by ``version_packages``)
VERSION_PACKAGES = ("numpy", "scipy", "sympy", "joblib", "becks-column-crossval")
#: crossval modules whose source determines a case's result (plus all of models/, reference/)
CASE_MODULES = ("simulators", "metrics", "suite", "runner", "cases")


def version_packages() -> tuple[str, ...]:
    """VERSION_PACKAGES plus the distribution of every registered engine that imports."""
    from models.engines import engine_classes
    dists = [c.distribution for c in engine_classes().values() if c.distribution]
    return tuple(dict.fromkeys([*VERSION_PACKAGES[:-1], *dists, VERSION_PACKAGES[-1]]))


def package_versions() -> dict[str, str | None]:
    from importlib.metadata import PackageNotFoundError, version
    out: dict[str, str | None] = {"python": platform.python_version()}
    for name in version_packages():
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def project_root() -> Path:
    return Path(__file__).resolve().parents[1]


def portable_path(path) -> str:
    """``path`` as stored in provenance: relative to the project when inside it (a shipped
    suite: ``crossval/suites/default.toml``), else its file name only -- never an absolute
    machine path."""
    p = Path(path).resolve()
    try:
        return p.relative_to(project_root()).as_posix()
    except ValueError:
        return p.name


def git_commit() -> str | None:
    """``git rev-parse HEAD`` of the project, or None (no git, not a repository, timeout)."""
    try:
        res = subprocess.run(["git", "rev-parse", "HEAD"], cwd=project_root(),
                             capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return res.stdout.strip() or None if res.returncode == 0 else None


def code_fingerprint(extra: tuple[str, ...] = ()) -> str:
    """sha256 over the source that computes a case: models/, reference/ and the crossval
    modules of CASE_MODULES (plus ``extra`` crossval modules, e.g. a study's)."""
    root = project_root()
    files = sorted(p for d in ("models", "reference") for p in (root / d).rglob("*.py"))
    files += [root / "crossval" / f"{m}.py" for m in CASE_MODULES + tuple(extra)]
    h = hashlib.sha256()
    for p in files:
        if p.exists():
            h.update(str(p.relative_to(root)).encode())
            h.update(p.read_bytes())
    return h.hexdigest()
