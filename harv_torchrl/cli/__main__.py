"""``python -m harv_torchrl.cli``: the ``harv`` command."""

import sys

from . import main

sys.exit(main())
