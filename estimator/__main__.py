"""``python -m estimator``: see :mod:`estimator.cli`."""

import sys

from .cli import main

sys.exit(main())
