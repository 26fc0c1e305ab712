"""``python -m intercept``: the command line (same as the ``intercept`` script)."""

import sys

from .cli import main

sys.exit(main())
