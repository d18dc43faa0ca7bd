"""``python -m estimator``: see :mod:`estimator.tools.cli`."""

import sys

from .tools.cli import main

sys.exit(main())
