"""Progress of long commands on stderr: a tqdm bar (done/total, rate, ETA) on a terminal,
one plain line per finished task otherwise, nothing with ``--quiet``.

Use it around any loop of tasks (suite cases, map chunks, study runs, benchmark rows)::

    from crossval.progress import Progress
    with Progress(len(tasks), "maps", unit="chunk") as bar:
        for t in tasks:
            bar.started(t.name)            # a line (or the bar's label) when a task starts
            ...
            bar.done(t.name, "ok", wall)   # one step of the bar / one plain line

Nothing here goes to stdout: a command's result (CSV, JSON, tables) is never mixed with
progress.
"""

from __future__ import annotations

import os
import sys

#: set by ``crossval --quiet`` (or CROSSVAL_QUIET=1): no progress at all
_QUIET = {"on": os.environ.get("CROSSVAL_QUIET", "") not in ("", "0")}


def set_quiet(quiet: bool) -> None:
    _QUIET["on"] = bool(quiet)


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
