"""``python -m hilgw.cli``."""

import sys

from hilgw.cli import main

sys.exit(main())
