"""Run the command line as ``python -m gcs.cli``."""

import sys

from . import main

sys.exit(main())
