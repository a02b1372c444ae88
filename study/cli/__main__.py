"""``python -m study.cli``: the ``driverloop`` command, for environments without its script."""

import sys

from study.cli import main

sys.exit(main())
