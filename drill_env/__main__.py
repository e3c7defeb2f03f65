"""``python -m drill_env`` runs the ``drill-env`` command line."""

import sys

from .cli import main

sys.exit(main())
