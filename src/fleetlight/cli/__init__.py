"""The ``fleetlight`` command line: one trial, a sweep, its report, the paper's protocol.

    fleetlight run --robots 6 --mode hybrid --policy precedence --seed 3 --gif trial.gif
    fleetlight run --map warehouse.map --cell-size 6 --robots 100 --lifelong --duration 600
    fleetlight experiment --robots 1-10 --trials 50 --policies paper,precedence --out results/sweep
    fleetlight report results/sweep
    fleetlight reproduce

Bad arguments print one line on stderr (``fleetlight <command>: error: ...``) and exit with
code 2; a sweep whose trials failed exits with 1; an interrupted one with 130 (rerun it to
resume). Progress and messages go to stderr, results (``--json``) to stdout.

The modules: :mod:`~fleetlight.cli.common` (exit codes, :class:`CliError`, the shared
options and checks), :mod:`~fleetlight.cli.output` (what the commands print),
:mod:`~fleetlight.cli.progress`, one module per command family (:mod:`~fleetlight.cli.run`,
:mod:`~fleetlight.cli.experiment`, :mod:`~fleetlight.cli.service`,
:mod:`~fleetlight.cli.duckietown`), and :mod:`~fleetlight.cli.app`, which registers them on
one app. Each imports only the ones before it in this list, never this package.
"""

from fleetlight.cli.app import app, main
from fleetlight.cli.common import CliError, kernels_need_compiling, live_view

__all__ = ["CliError", "app", "kernels_need_compiling", "live_view", "main"]
