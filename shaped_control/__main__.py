"""`python -m shaped_control` is the `shaped-control` command."""

import sys

from shaped_control.cli import main

sys.exit(main())
