"""Processes: how a ``crossval`` run ends when it is told to, or when its parent is gone.

* SIGTERM and SIGHUP in the command line process raise ``Terminated`` (a KeyboardInterrupt),
  so they take the same path as Ctrl-C (SIGINT): every ``finally`` runs -- ``atomic_write``
  removes its temporary file, the results lock is released, joblib/loky shuts its workers
  down -- and the command exits 130 (SIGINT) or 143 (SIGTERM, SIGHUP) with one line.
* Every pool worker starts, as its loky initializer (``watch_parent``), a daemon thread
  watching the parent: when the parent is gone (killed with SIGKILL, or crashed: the worker
  is re-parented), the worker ends itself within ``WATCH_INTERVAL`` seconds instead of
  computing on for nobody. Workers write no files (the parent stores
  every result), so nothing is left half-written by a worker.
* What a SIGKILL of the parent leaves behind (temporary files of an interrupted write, a
  stale lock) is cleaned by the next run into the same results folder.
"""

from __future__ import annotations

import contextlib
import errno
import os
import signal
import threading
import time

#: s between two checks of the parent by a worker's watchdog
WATCH_INTERVAL = 0.5

#: exit code of a command ended by SIGTERM / SIGHUP (128 + 15, as a shell reports it)
EXIT_TERMINATED = 143


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP turned into an exception, so that cleanup code runs."""

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(signal.Signals(signum).name)


def _raise_terminated(signum, frame):
    raise Terminated(signum)


@contextlib.contextmanager
def terminate_as_interrupt():
    """Within the block, SIGTERM and SIGHUP raise ``Terminated``; the previous handlers are
    restored afterwards. A no-op outside the main thread (signals go to the main thread)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {}
    for sig in (signal.SIGTERM, signal.SIGHUP):
        previous[sig] = signal.signal(sig, _raise_terminated)
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


_watching: list[int] = []


def watch_parent(parent_pid: int, interval: float = WATCH_INTERVAL) -> None:
    """Start (once per process) a daemon thread that ends this process as soon as its
    parent is no longer ``parent_pid`` (the parent died and the process was re-parented)."""
    if _watching or os.getpid() == parent_pid:
        return
    _watching.append(parent_pid)

    def loop():
        while True:
            time.sleep(interval)
            if os.getppid() != parent_pid:
                os._exit(EXIT_TERMINATED)

    threading.Thread(target=loop, name="crossval-parent-watch", daemon=True).start()


# -- one line for every resource error --------------------------------------------------------
def _shorten(line: str, most: int = 400) -> str:
    """``line`` cut to ``most`` characters (a path of thousands is shown by its two ends)."""
    return line if len(line) <= most else f"{line[:most // 2]}...{line[-most // 2:]}"


def _os_line(exc: OSError) -> str:
    import errno as errno_
    name = errno_.errorcode.get(exc.errno, "") if exc.errno else ""
    what = exc.strerror or str(exc) or type(exc).__name__
    where = f"{exc.filename}: " if exc.filename is not None else ""
    if exc.filename2 is not None:
        where = f"{exc.filename} -> {exc.filename2}: "
    return f"{where}{what}" + (f" ({name})" if name else "")


#: system errors on a path that the user fixes by changing the path or freeing the
#: resource (exit 2); any other errno is an internal error (exit 3)
USER_FIXABLE_ERRNOS = frozenset(getattr(errno, name) for name in (
    "ENOSPC", "EDQUOT", "EFBIG", "EROFS", "EACCES", "EPERM", "ENOTDIR", "EISDIR", "ENOENT",
    "ENAMETOOLONG", "ELOOP", "EEXIST", "ENOTEMPTY", "EXDEV") if hasattr(errno, name))


def exit_line(exc: BaseException) -> tuple[int, str] | None:
    """(exit code, one line without the ``crossval: error:`` prefix) of an exception that
    ended a command, or None when it is none of these (``crossval.errors`` decides then):

    * a path refused (a link, a device, a FIFO, a path outside its folder:
      ``crossval.paths``), a results folder refused (``FolderError``), an optional package
      not installed: bad input, exit 2;
    * a system error on a path that the user fixes by another path or by freeing the
      resource (``USER_FIXABLE_ERRNOS``: ENOSPC, EDQUOT, EROFS, EACCES, ENOTDIR, ENOENT,
      ...: the path and the reason) and MemoryError (the size asked for): exit 2 too, one
      line; what it wrote is not left half-written (``crossval.paths.safe_atomic_write``);
    * any other system error (EIO, EMFILE, ...): exit 3 (``crossval.errors.EXIT_INTERNAL``),
      one line. The rule is ``crossval.errors``' table."""
    from crossval.errors import EXIT_BAD_INPUT, EXIT_INTERNAL
    from crossval.integrity import FolderError
    from crossval.paths import OutputPathError, UnsafePathError
    if isinstance(exc, (UnsafePathError, OutputPathError, FolderError)):
        return EXIT_BAD_INPUT, str(exc)
    if isinstance(exc, ModuleNotFoundError) and exc.name:
        return EXIT_BAD_INPUT, (f"needs the optional package '{exc.name.split('.')[0]}', which "
                                "is not installed")
    if isinstance(exc, OSError) and exc.errno == errno.ENAMETOOLONG:   # a path given too long
        return EXIT_BAD_INPUT, _shorten(_os_line(exc))
    if isinstance(exc, ValueError) and "null byte" in str(exc):       # a NUL in a path given
        return EXIT_BAD_INPUT, "a path given contains a NUL byte"
    if isinstance(exc, OSError):
        fixable = exc.errno in USER_FIXABLE_ERRNOS
        return (EXIT_BAD_INPUT if fixable else EXIT_INTERNAL), _shorten(_os_line(exc))
    if isinstance(exc, MemoryError):
        size = " ".join(str(exc).split()) or "an allocation failed"
        return EXIT_BAD_INPUT, (f"out of memory: {size}; ask for a smaller run (fewer samples, "
                                "cells or links)")
    return None
