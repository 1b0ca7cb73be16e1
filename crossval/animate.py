"""``crossval animate RESULTS CASE --out FILE.gif|.mp4``: the column's motion in one stored case,
drawn from the stored trajectories (exact ODE, the paper's Eq. (41) and one engine overlaid),
written with matplotlib's animation writers (Pillow for GIF; MP4 only where ffmpeg exists).

Plotting only: nothing is simulated; the angles are ``Results.trajectories(CASE)``, sampled
every ``crossval.report.player.FRAME_DT`` seconds (linear interpolation of the stored
samples).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from models.column import ParameterError

#: frames per second of the written file (with FRAME_DT = 0.04 s: real time)
FPS = 25
#: pixels per inch of the frames (a 3.6 x 4.6 in figure -> 288 x 368 px)
DPI = 80
#: the suffixes and the writer each needs
WRITERS = {".gif": "pillow", ".mp4": "ffmpeg"}


class WriterUnavailable(RuntimeError):
    """The writer a suffix needs is not installed here (its message is one line)."""


def writer_for(out: Path) -> str:
    """The matplotlib writer name for ``out``; ParameterError for an unknown suffix,
    WriterUnavailable when its writer is not installed."""
    from matplotlib import animation
    suffix = out.suffix.lower()
    if suffix not in WRITERS:
        raise ParameterError("out", str(out), "must end in " + " or ".join(WRITERS))
    name = WRITERS[suffix]
    if not animation.writers.is_available(name):
        raise WriterUnavailable(f"{out.name}: writing {suffix} needs {name}, which is not "
                                "installed here; write a .gif instead")
    return name


def frames_of(results_dir, case: str, max_seconds: float | None = None):
    """(t (n,) s, {simulator: q (n, 2) rad}, the case in words) of the stored case: exact,
    paper and one engine resampled on the player's frame grid; ParameterError for an unknown
    case."""
    from crossval.report import player
    from crossval.results import load_results
    res = load_results(results_dir)
    names = [c["case"] for c in res.cases]
    if case not in names:
        raise ParameterError("case", case, "must be one of the stored cases: " + ", ".join(names))
    trajs = res.trajectories(case)
    sims = [n for n in ("exact", "paper") if n in trajs] or [
        n for n in ("exact", "consistent") if n in trajs]
    engine = player.engine_of(trajs)
    sims += [engine] if engine else []
    if not sims:
        raise ParameterError("case", case, "has no stored trajectory of exact, paper or an engine")
    t0 = float(trajs[sims[0]].t[0])
    t1 = min(float(trajs[n].t[-1]) for n in sims)
    if max_seconds is not None:
        t1 = min(t1, t0 + max_seconds)
    t = player.frame_times(t0, t1)
    from crossval.report.sections.cases import case_words
    row = next(c for c in res.cases if c["case"] == case)
    return t, {n: player.resample(trajs[n].t, trajs[n].q, t) for n in sims}, case_words(row)


def figure_and_update(t: np.ndarray, q: dict[str, np.ndarray], title: str, L: float = 1.0):
    """(Figure, update(i) -> artists) drawing the overlaid columns at frame i; ``q``: name ->
    (n, N) link angles (the drawing keeps the two-bar column's height 2L for any N)."""
    from matplotlib.figure import Figure

    from crossval import plots
    # the extent of every node over the run (plus a margin), so that the column fills the frame
    xs = [np.cumsum(2 * L / qq.shape[1] * np.sin(qq), axis=1) for qq in q.values()]
    x_max = max(0.5 * L, max(float(np.max(np.abs(x))) for x in xs)) + 0.25 * L
    fig = Figure(figsize=(3.6, 4.6), layout="constrained")
    ax = fig.subplots()
    ax.set_aspect("equal")
    ax.set_xlim(-x_max, x_max)
    ax.set_ylim(-0.25 * L, 2.25 * L)
    ax.fill_between([-0.5 * L, 0.5 * L], [-0.12 * L] * 2, [0, 0], color="#dddddd", lw=0)
    ax.plot([0, 0], [0, 2 * L], color="#bbbbbb", ls="--", lw=0.8)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    import textwrap
    ax.set_title("\n".join(textwrap.wrap(title, 44)), fontsize=7.5)
    lines = {}
    for k, n in enumerate(q):
        s = plots.style(n)
        (ln,) = ax.plot([], [], color=s["color"], ls=s["ls"], lw=2.4 if k == 0 else 1.6,
                        marker="o", ms=7 if k == 0 else 5, label=s["label"])
        lines[n] = ln
    clock = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=8)
    fig.legend(loc="outside lower center", ncols=1, fontsize=7, frameon=False)

    def update(i: int):
        for n, ln in lines.items():
            angles = q[n][i]                      # (N,) absolute link angles
            link = 2 * L / len(angles)            # the column's height 2L in N links
            x = np.concatenate([[0.0], np.cumsum(link * np.sin(angles))])
            y = np.concatenate([[0.0], np.cumsum(link * np.cos(angles))])
            ln.set_data(x, y)
        clock.set_text(f"t = {t[i]:.2f} s")
        return [*lines.values(), clock]

    return fig, update


def animate(results_dir, case: str, out, max_seconds: float | None = None) -> Path:
    """Write the animation of ``case`` to ``out`` (.gif or .mp4); returns its path. The file is
    written to a temporary name beside ``out`` and renamed when complete."""
    from matplotlib import animation

    out = Path(out)
    writer = writer_for(out)
    t, q, words = frames_of(results_dir, case, max_seconds)
    fig, update = figure_and_update(t, q, words)
    anim = animation.FuncAnimation(fig, update, frames=len(t), blit=False)
    tmp = out.with_name(f".{out.name}.partial{out.suffix}")
    try:
        anim.save(tmp, writer=writer, fps=FPS, dpi=DPI)
        tmp.replace(out)
    finally:
        if tmp.exists():
            tmp.unlink()
    return out


def cmd_animate(args) -> int:
    """``crossval animate RESULTS CASE --out FILE.gif|.mp4``: exit 0 when written, 2 on bad
    input or a writer that is not installed (one line on stderr)."""
    import sys

    from crossval.errors import EXIT_BAD_INPUT, EXIT_OK
    if not Path(args.results_dir).is_dir():
        raise ParameterError("results_dir", args.results_dir, "must be a folder written by "
                             "`crossval run`")
    if args.seconds is not None:
        from models.column import check_real
        check_real("--seconds", args.seconds, lower=0.0, unit="s")
    from crossval.cli.common import writable
    writable("file", "--out", args.out)   # a regular file: no link, no device replaced
    try:
        out = animate(args.results_dir, args.case, args.out, args.seconds)
    except WriterUnavailable as exc:
        print(f"crossval animate: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"crossval: animation written to {out} ({out.stat().st_size} bytes)")
    return EXIT_OK

