"""``python -m armlab``: the command line."""

import sys

from armlab.app.cli import main

sys.exit(main())
