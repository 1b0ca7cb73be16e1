"""Progress of long commands on stderr: a tqdm bar (done/total, rate, ETA) on a terminal,
one plain line per finished task otherwise, nothing with ``--quiet``.

Use it around any loop of tasks (suite cases, map chunks, study runs, benchmark rows)::

    from crossval.progress import Progress
    with Progress(len(tasks), "maps", unit="chunk") as bar:
        for t in tasks:
            bar.started(t.name)            # a line (or the bar's label) when a task starts
            ...
            bar.done(t.name, "ok", wall)   # one step of the bar / one plain line

Inside a study (or any long loop run as one task), ``steps`` reports the loop's own
units -- cells, rows, runs -- under the name of the task it runs in (``crossval.executor``
sets it with ``task``)::

    from crossval import progress
    with progress.steps(len(cells), "cell") as step:
        for cell in cells:
            ...
            step()                         # one cell done

On a terminal, in the process that drives the command, that is a second tqdm bar (rate,
ETA) under the suite's; elsewhere -- a pool worker, a pipe, a log file -- a plain line at
most every ``LINE_INTERVAL_S`` seconds with done/total, rate and ETA, and one at the end;
nothing with ``--quiet`` (which reaches the workers through ``CROSSVAL_QUIET``).

Nothing here goes to stdout: a command's result (CSV, JSON, tables) is never mixed with
progress.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time

#: set by ``crossval --quiet`` (or CROSSVAL_QUIET=1): no progress at all
_QUIET = {"on": os.environ.get("CROSSVAL_QUIET", "") not in ("", "0")}
#: the process that drives the command (the first to import this module; pool workers
#: inherit the variable, so they know they are not it)
_MAIN_PID = int(os.environ.setdefault("CROSSVAL_MAIN_PID", str(os.getpid())))
#: a worker's (or a non-terminal's) ``steps`` prints at most one line per this many seconds
LINE_INTERVAL_S = 15.0
#: the task ``steps`` reports under (``task``), and the tqdm bars open in this process
_STATE = {"task": None, "bars": 0}


def set_quiet(quiet: bool) -> None:
    """Quiet on/off, here and in the worker processes started from now on."""
    _QUIET["on"] = bool(quiet)
    os.environ["CROSSVAL_QUIET"] = "1" if quiet else "0"


def is_quiet() -> bool:
    return _QUIET["on"]


class Progress:
    """Progress of ``total`` tasks labelled ``label``.

    tty: True a tqdm bar, False plain lines, None: a bar if stderr is a terminal. Quiet
    (``set_quiet``) wins over both.
    """

    def __init__(self, total: int, label: str, tty: bool | None = None, unit: str = "task"):
        self.total, self.n, self.label, self.unit = total, 0, label, unit
        self.quiet = is_quiet()
        self.tty = sys.stderr.isatty() if tty is None else tty
        self.bar = None
        if self.tty and total and not self.quiet:
            from tqdm import tqdm
            self.bar = tqdm(total=total, desc=label, unit=unit, file=sys.stderr,
                            dynamic_ncols=True)
            _STATE["bars"] += 1

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def _line(self, text: str) -> None:
        if not self.quiet:
            print(f"crossval: {text}", file=sys.stderr, flush=True)

    def begin(self, names, workers: int | None = None) -> None:
        """One line when the run starts: how many tasks, on how many workers, which."""
        names = list(names)
        if not names:
            return
        shown = ", ".join(names[:6]) + (f", ... ({len(names) - 6} more)" if len(names) > 6 else "")
        where = f" on {workers} worker(s)" if workers else ""
        text = f"{self.label}: starting {len(names)} {self.unit}(s){where}: {shown}"
        if self.bar is not None:
            self.bar.write(f"crossval: {text}", file=sys.stderr)
        else:
            self._line(text)

    def started(self, name: str) -> None:
        """A task starts (callers that run tasks one by one)."""
        if self.bar is not None:
            self.bar.set_postfix_str(f"{name} ...", refresh=True)
        else:
            self._line(f"[{self.n + 1:>{len(str(self.total))}}/{self.total}] {name} started")

    def done(self, name: str, status: str, wall: float | None = None, note: str = "") -> None:
        self.n += 1
        text = f"{name} {status}" + (f" {wall:.1f} s" if wall is not None else "") + note
        if self.bar is not None:
            self.bar.set_postfix_str(text, refresh=False)
            self.bar.update(1)
        else:
            self._line(f"[{self.n:>{len(str(self.total))}}/{self.total}] {text}")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None
            _STATE["bars"] -= 1


@contextlib.contextmanager
def task(label: str):
    """Run the block as the task ``label``: ``steps`` inside it report under that name
    (``crossval.executor`` wraps every study in it)."""
    before = _STATE["task"]
    _STATE["task"] = label
    try:
        yield
    finally:
        _STATE["task"] = before


def _clock(seconds: float) -> str:
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    return f"{h}:{rest // 60:02d}:{rest % 60:02d}" if h else f"{rest // 60}:{rest % 60:02d}"


class Steps:
    """Progress of one long loop of ``total`` units (see the module docstring): call the
    object once per unit done (``step()``, or ``step(k)`` for k units)."""

    def __init__(self, total: int, unit: str = "step", label: str | None = None,
                 tty: bool | None = None, interval: float | None = None):
        self.total, self.n, self.unit = int(total), 0, unit
        self.label = label or _STATE["task"] or "crossval"
        self.quiet = is_quiet()
        self.interval = LINE_INTERVAL_S if interval is None else interval
        self.t0 = self.last = time.monotonic()
        tty = sys.stderr.isatty() if tty is None else tty
        self.bar = None
        if tty and os.getpid() == _MAIN_PID and self.total > 0 and not self.quiet:
            from tqdm import tqdm
            self.bar = tqdm(total=self.total, desc=self.label, unit=unit, file=sys.stderr,
                            dynamic_ncols=True, position=_STATE["bars"],
                            leave=_STATE["bars"] == 0)   # under a suite bar: cleared at the end
            _STATE["bars"] += 1

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def line(self) -> str:
        """done/total, rate and ETA, as the plain line shows them."""
        elapsed = time.monotonic() - self.t0
        rate = self.n / elapsed if elapsed > 0 else 0.0
        text = (f"{self.label}: {self.n}/{self.total} {self.unit}s "
                f"({100.0 * self.n / max(self.total, 1):.0f} %)")
        if rate > 0 and self.n < self.total:
            text += (f", {rate:.3g} {self.unit}s/s, ETA {_clock((self.total - self.n) / rate)}")
        elif self.n >= self.total:
            text += f" in {_clock(elapsed)}"
        return text

    def __call__(self, k: int = 1) -> None:
        self.n += k
        from crossval.study_budget import checkpoint
        checkpoint(k, self.unit)        # a study's budget (crossval.study_budget), if any
        if self.bar is not None:
            self.bar.update(k)
            return
        now = time.monotonic()
        if not self.quiet and self.n < self.total and now - self.last >= self.interval:
            self.last = now
            print(f"crossval: {self.line()}", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None
            _STATE["bars"] -= 1
        elif not self.quiet and self.total > 0 and self.n > 0:
            print(f"crossval: {self.line()}", file=sys.stderr, flush=True)
            self.quiet = True      # one final line, however often close is called


def steps(total: int, unit: str = "step", label: str | None = None, **kw) -> Steps:
    """The progress of a study's (or any task's) long loop: ``with steps(n, "cell") as
    step: ... step()`` (see the module docstring)."""
    return Steps(total, unit, label, **kw)
