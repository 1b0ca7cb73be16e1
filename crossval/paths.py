"""Output paths checked before any computation: every ``crossval`` command that writes calls
``check_output_file`` / ``check_output_dir`` on each path it will write, first.

A path passes when it can be written as asked: a file path is not a directory, no part of
it lies under a regular file, and the folder it goes into (or the nearest existing one, if
it is to be created) accepts a new file -- tried by creating and removing a probe file, so
that read-only mounts, permissions and ACLs are all judged as the later write would be.
Nothing is left behind and no folder is created by the check.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


class OutputPathError(ValueError):
    """An output path that cannot be written: one line naming the flag, the path and why."""

    def __init__(self, flag: str, path, reason: str):
        self.flag, self.path, self.reason = flag, str(path), reason
        super().__init__(f"{flag} {path}: {reason}")


def _nearest_existing(path: Path, flag: str, shown) -> Path:
    """The nearest existing ancestor of ``path`` (itself excluded); it must be a folder."""
    for parent in path.parents:
        if parent.exists() or parent.is_symlink():
            if not parent.is_dir():
                raise OutputPathError(flag, shown, f"{parent} is not a directory (a file is in "
                                      "the way)")
            return parent
    return Path.cwd()


def _probe(folder: Path, flag: str, shown) -> None:
    """Create and remove a file in ``folder``: the test a real write would face."""
    try:
        fd, name = tempfile.mkstemp(prefix=".crossval-probe.", dir=folder)
    except OSError as exc:
        raise OutputPathError(flag, shown, f"folder {folder} is not writable "
                              f"({exc.strerror or type(exc).__name__})") from None
    os.close(fd)
    os.unlink(name)


def check_output_file(flag: str, path) -> Path:
    """Raise OutputPathError unless ``path`` can be written as a file (made or replaced)."""
    p = Path(path)
    if str(path) == "" or p.name in ("", ".", ".."):
        raise OutputPathError(flag, path, "is not a file name")
    if p.is_dir():
        raise OutputPathError(flag, path, "is a directory; give a file name")
    folder = p.parent if p.parent.is_dir() else _nearest_existing(p, flag, path)
    if p.exists() and not os.access(p, os.W_OK) and os.geteuid() != 0:
        raise OutputPathError(flag, path, "exists and is not writable")
    _probe(folder, flag, path)
    return p


def check_output_dir(flag: str, path) -> Path:
    """Raise OutputPathError unless ``path`` is, or can be made as, a writable folder."""
    p = Path(path)
    if str(path) == "":
        raise OutputPathError(flag, path, "is not a folder name")
    if p.exists() and not p.is_dir():
        raise OutputPathError(flag, path, "exists and is not a directory")
    _probe(p if p.is_dir() else _nearest_existing(p, flag, path), flag, path)
    return p
