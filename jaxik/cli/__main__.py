"""``python -m jaxik.cli``: the command line (``python -m jaxik`` is the console script itself)."""

import sys

from ._app import main

sys.exit(main())
