"""`python -m referee`: the referee process (same as `cbrsoccer referee`)."""

import sys

from bus.command import main
from referee import referee_cli

sys.exit(main("python -m referee", referee_cli.configure, referee_cli.run))
