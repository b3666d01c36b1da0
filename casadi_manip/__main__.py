"""``python -m casadi_manip``: the command line (the same as ``casadi-manip``)."""

import sys

from .cli.main import main

sys.exit(main())
