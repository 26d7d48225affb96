"""``python -m fleetlight``: the command line (as the ``fleetlight`` script)."""

from fleetlight.cli.app import main

main()
