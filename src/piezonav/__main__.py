"""``python -m piezonav`` is the ``piezonav`` command."""

import sys

from piezonav.cli import main

sys.exit(main())
