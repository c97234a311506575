"""``python -m rollingknee``: same as the ``rollingknee`` command."""

import sys

from .cli import main

sys.exit(main())
