"""`python -m etc_cosim`: the same as the `etc-cosim` command."""

import sys

from etc_cosim.shell.cli import main

sys.exit(main())
