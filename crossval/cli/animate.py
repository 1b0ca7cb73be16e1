"""``crossval animate RESULTS CASE --out FILE.gif|.mp4``: the column's motion in one stored case
(``crossval.animate``)."""

from __future__ import annotations

HELP = ("animate one stored case: exact, the paper's Eq. (41) and one engine overlaid -> GIF "
        "(or MP4 where ffmpeg exists)")


def add_arguments(s) -> None:
    s.add_argument("results_dir", metavar="RESULTS", help="results folder written by "
                   "`crossval run`")
    s.add_argument("case", metavar="CASE", help="a case of that folder (see its cases.csv)")
    s.add_argument("--out", required=True, metavar="FILE.gif|FILE.mp4",
                   help="the file to write: .gif (Pillow) or .mp4 (needs ffmpeg)")
    s.add_argument("--seconds", type=float, default=None, metavar="S",
                   help="at most this many seconds of motion from the start (default: all)")


def run(args) -> int:
    from crossval.animate import cmd_animate
    return cmd_animate(args)
