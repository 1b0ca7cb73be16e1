"""The README names only things that exist: every file and module of its layout table, every
``python -m`` module, every ``crossval`` command and each of its ``--flags``, every simulator
NAME and parameter KEY. Cheap (no simulation), and it catches docs drifting from the code."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")


def _section(title: str) -> str:
    start = README.index(f"## {title}")
    end = README.find("\n## ", start + 1)
    return README[start:end if end != -1 else None]


def _layout_rows() -> list[tuple[str, list[str]]]:
    """(folder, backticked names of its row) of the layout table."""
    rows = []
    for line in _section("Layout").splitlines():
        m = re.match(r"^\|\s*`([\w./-]+/)`\s*\|(.*)\|\s*$", line)
        if m:
            rows.append((m.group(1), re.findall(r"`([^`]+)`", m.group(2))))
    return rows


def _is_path(name: str) -> bool:
    return bool(re.fullmatch(r"[\w.*/-]+", name)) and (
        name.endswith("/") or re.search(r"\.(py|md|toml|json|txt)$", name) is not None)


def test_layout_table_names_existing_files():
    rows = _layout_rows()
    assert {folder for folder, _ in rows} >= {"models/", "reference/", "crossval/", "tests/"}
    missing = []
    for folder, names in rows:
        assert (ROOT / folder).is_dir(), folder
        for name in filter(_is_path, names):
            # a path is relative to the project when it starts with a top folder, else to the row's
            base = ROOT if name.split("/")[0] + "/" in {f for f, _ in rows} else ROOT / folder
            if not list(base.glob(name.rstrip("/"))):
                missing.append(f"{folder} row: {name}")
    assert not missing, f"the README layout names files that do not exist: {missing}"


def test_python_m_modules_exist():
    modules = sorted(set(re.findall(r"python -m ([\w.]+)", README)))
    assert "reference.derivation" in modules
    missing = [m for m in modules if m != "pytest" and importlib.util.find_spec(m) is None]
    assert not missing, f"README runs modules that do not exist: {missing}"


def _subparsers():
    from crossval.cli import build_parser
    parser = build_parser()
    action = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return action.choices


#: options the README documents ahead of their landing, each with the issue that lands it;
#: the test fails once an option exists, so that its entry is removed here
PENDING_OPTIONS: dict[tuple[str, str], str] = {}


def test_crossval_commands_and_flags_exist():
    subs = _subparsers()
    commands = re.findall(r"`crossval (\w+)([^`]*)`", README)
    commands += re.findall(r"^crossval (\w+)(.*)$", README, flags=re.M)
    assert {"run", "report", "simulate", "stability", "golden", "bench"} <= {c for c, _ in commands}
    problems = []
    for cmd, rest in commands:
        if cmd not in subs:
            problems.append(f"crossval {cmd}: no such command")
            continue
        known = {s for a in subs[cmd]._actions for s in a.option_strings}
        problems += [f"crossval {cmd} {flag}: no such option"
                     for flag in re.findall(r"(--[\w-]+)", rest.split("#")[0])
                     if flag not in known and (cmd, flag) not in PENDING_OPTIONS]
    for (cmd, flag), why in PENDING_OPTIONS.items():
        known = {s for a in subs[cmd]._actions for s in a.option_strings}
        if flag in known:
            problems.append(f"crossval {cmd} {flag} exists now ({why}): remove it from "
                            "PENDING_OPTIONS in tests/test_readme.py")
    assert not problems, problems


@pytest.mark.parametrize("what", ["NAME", "KEY"])
def test_simulator_names_and_parameter_keys_exist(what):
    """The paragraph "NAME is ..." (up to the next "KEY is" or blank line) names simulators,
    "KEY is ..." parameter fields: every plain backticked word in it must be one."""
    from crossval.simulators import SIMULATORS
    from models.column import ColumnParams
    m = re.search(rf"^{what} is (.*?)(?=^KEY is |\n\n)", README, flags=re.M | re.S)
    assert m, f"README lists no {what}"
    listed = [w for w in re.findall(r"`([^`]+)`", m.group(1)) if re.fullmatch(r"[A-Za-z][\w-]*", w)]
    assert listed, f"README's {what} paragraph names nothing"
    known = set(SIMULATORS) if what == "NAME" else set(ColumnParams.field_names())
    assert set(listed) <= known, f"{what}: {sorted(set(listed) - known)} do not exist"
