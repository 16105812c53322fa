"""``python -m sb3_gae.diagnostics``."""

import sys

from sb3_gae.diagnostics.command import main

sys.exit(main())
