"""``python -m uuv_marl`` is the ``uuv-marl`` command."""

import sys

from uuv_marl.cli import main

sys.exit(main())
