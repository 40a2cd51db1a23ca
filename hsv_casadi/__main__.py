"""``python -m hsv_casadi``: the same CLI as the ``hsv-casadi`` console script."""

import sys

from hsv_casadi.cli import main

sys.exit(main())
