"""``python -m casadi_manip.cli``: the command line."""

import sys

from .cli.main import main

sys.exit(main())
