"""``python -m fleetlight``: the command line (as the ``fleetlight`` script)."""

from fleetlight.cli import main

main()
