"""``python -m tools.hostile_campaign [--list] [--area a,b]``: see :mod:`tools.hostile_campaign`."""

import sys

from .runner import main

sys.exit(main(sys.argv[1:]))
