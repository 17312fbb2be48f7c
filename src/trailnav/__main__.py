"""``python -m trailnav``."""

import sys

from trailnav.cli.main import main

sys.exit(main())
