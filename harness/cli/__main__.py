"""`python3 -m harness.cli`: the same as the `sma-cosim` command."""

import sys

from harness.cli.main import main

sys.exit(main())
