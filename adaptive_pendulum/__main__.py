"""`python -m adaptive_pendulum ...` is the `adaptive-pendulum` command."""

import sys

from .app.cli import main

sys.exit(main())
