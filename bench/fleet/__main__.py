"""`python -m harpia.bench.fleet` (and `harpia bench fleet`, which runs this with runpy)."""

from __future__ import annotations

import sys

from harpia.bench.fleet import main

if __name__ == "__main__":
    sys.exit(main())
