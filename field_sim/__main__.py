"""`python -m field_sim`: the simulator process (same as `cbrsoccer sim`)."""

import sys

from bus.command import main
from field_sim import cli

sys.exit(main("python -m field_sim", cli.configure, cli.run))
