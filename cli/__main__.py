"""`python -m harpia`: the same entry as the `harpia` command."""

import sys

from harpia.cli import main

sys.exit(main())
