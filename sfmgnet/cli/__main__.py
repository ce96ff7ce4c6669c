"""``python -m sfmgnet.cli``."""

import sys

from sfmgnet.cli import main

sys.exit(main())
