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
