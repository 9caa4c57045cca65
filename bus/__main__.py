"""`python -m bus`: the Zenoh router (same as `cbrsoccer router`)."""

import sys

from bus import router
from bus.command import main

sys.exit(main("python -m bus", router.configure, router.run))
