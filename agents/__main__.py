"""`python -m agents`: one robot process (same as `cbrsoccer robot`)."""

import sys

from agents import cli
from bus.command import main

sys.exit(main("python -m agents", cli.configure, cli.run))
