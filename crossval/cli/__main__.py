"""``python -m crossval.cli`` is ``crossval``."""

import sys

from crossval.cli import main

sys.exit(main())
