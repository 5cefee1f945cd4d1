"""``python -m dynshape.cli``: the ``dynshape`` command."""

import sys

from dynshape.cli import main

sys.exit(main())
