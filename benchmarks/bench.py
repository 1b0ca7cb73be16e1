"""Run the benchmark without the console script: ``python benchmarks/bench.py [--n N] [--quick]``.

The same as ``crossval bench`` (the measurements live in ``crossval/bench.py``).
"""

import sys

from crossval.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
