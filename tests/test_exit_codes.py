"""The exit-code table (``crossval.errors.EXIT_CODES``): every code is reached by a command
through the CLI's one handler, and the help and docs/cli.md show the same table.

The rule under test: 2 is whatever the user can fix by changing the command or its paths
(a bad value, an unsafe path, a path or size the machine refuses for what was asked: disk
full, quota, read-only, permission, no such folder, out of memory); 3 is what no change of
input fixes (a bug, an I/O error).
"""

from __future__ import annotations

import errno
import os

import pytest

from crossval.cli import EPILOG, main
from crossval.errors import (EXIT_BAD_INPUT, EXIT_CHECK_FAILED, EXIT_CODES, EXIT_INTERNAL,
                             EXIT_INTERRUPTED, EXIT_OK, EXIT_TERMINATED, exit_code_and_message)
from tests.conftest import TESTS_DIR

REPO_ROOT = TESTS_DIR.parent


def _last_err(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    return err[-1] if err else ""


def test_the_table_is_what_the_help_and_the_docs_show():
    codes = [c for c, _ in EXIT_CODES]
    assert codes == sorted(set(codes)) == [0, 1, 2, 3, 130, 143]
    for code, _ in EXIT_CODES:
        assert f"; {code} " in EPILOG or EPILOG.startswith(f"exit codes: {code} "), code
    docs = (REPO_ROOT / "docs" / "cli.md").read_text()
    for code, meaning in EXIT_CODES:
        assert f"| {code} | {meaning} |" in docs, code


@pytest.mark.parametrize("err,code", [
    (errno.ENOSPC, EXIT_BAD_INPUT), (errno.EDQUOT, EXIT_BAD_INPUT), (errno.EROFS, EXIT_BAD_INPUT),
    (errno.EACCES, EXIT_BAD_INPUT), (errno.EPERM, EXIT_BAD_INPUT), (errno.ENOTDIR, EXIT_BAD_INPUT),
    (errno.EISDIR, EXIT_BAD_INPUT), (errno.ENOENT, EXIT_BAD_INPUT),
    (errno.ENAMETOOLONG, EXIT_BAD_INPUT),
    (errno.EIO, EXIT_INTERNAL), (errno.EMFILE, EXIT_INTERNAL), (errno.EBUSY, EXIT_INTERNAL),
])
def test_system_errors_map_by_whether_the_user_can_fix_them(err, code):
    exc = OSError(err, os.strerror(err), "out/run.json")
    got, line = exit_code_and_message(exc)
    assert got == code, (errno.errorcode[err], got, line)
    assert line == f"error: out/run.json: {os.strerror(err)} ({errno.errorcode[err]})"


def test_memory_error_is_the_size_asked_for():
    code, line = exit_code_and_message(MemoryError("Unable to allocate 74.5 GiB"))
    assert code == EXIT_BAD_INPUT and "74.5 GiB" in line and "smaller run" in line


def _raising(exc):
    def run(args):
        raise exc
    return run


@pytest.mark.parametrize("argv,setup,code,line", [
    (["help"], None, EXIT_OK, r"^$"),
    (["simulate", "--engine", "exact", "--q0", "0.1,0.1", "--t-end", "1", "--max-steps", "5"],
     None, EXIT_CHECK_FAILED, r"^crossval: exact: budget at t = .* step budget of 5 steps spent"),
    (["stability", "--param", "m=-1"], None, EXIT_BAD_INPUT, r"^crossval: error: .*\bm\b"),
    (["stability"], _raising(OSError(errno.EROFS, os.strerror(errno.EROFS), "res/x.json")),
     EXIT_BAD_INPUT, r"^crossval: error: res/x.json: Read-only file system \(EROFS\)$"),
    (["stability"], _raising(OSError(errno.EIO, os.strerror(errno.EIO), "res/x.json")),
     EXIT_INTERNAL, r"^crossval: error: res/x.json: Input/output error \(EIO\)$"),
    (["stability"], _raising(ZeroDivisionError("a bug")), EXIT_INTERNAL,
     r"^crossval: internal error: ZeroDivisionError: a bug \(set CROSSVAL_TRACEBACK=1"),
    (["stability"], _raising(KeyboardInterrupt()), EXIT_INTERRUPTED, r"interrupted"),
    (["stability"], "terminated", EXIT_TERMINATED, r"terminated \(SIGTERM\)"),
], ids=["0-success", "1-budget", "2-bad-value", "2-read-only", "3-io-error", "3-bug",
        "130-interrupted", "143-terminated"])
def test_every_code_through_the_one_handler(argv, setup, code, line, capsys, monkeypatch,
                                            tmp_path):
    import re
    import signal

    import crossval.cli.stability as stab
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("CROSSVAL_TRACEBACK", raising=False)
    if setup == "terminated":
        from crossval.lifecycle import Terminated
        setup = _raising(Terminated(signal.SIGTERM))
    if setup is not None:
        monkeypatch.setattr(stab, "run", setup)
    assert main(argv) == code
    last = _last_err(capsys)
    assert re.search(line, last), last
    assert list(tmp_path.iterdir()) == []       # nothing written by any of them
