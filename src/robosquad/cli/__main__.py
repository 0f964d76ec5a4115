"""``python -m robosquad.cli``."""

import sys

from . import main

sys.exit(main())
