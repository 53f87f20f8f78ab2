"""``python -m cfframe.cli``: the ``cfframe`` command line."""

import sys

from . import main

sys.exit(main())
