"""Sweeps of the paper's study: plans and seeds, parallel and cluster execution, results
tables, statistics and the report.

>>> from fleetlight.experiments import SweepPlan
>>> [s.key for s in SweepPlan(robot_counts=(2,), trials=1).specs()]
['hybrid-n02-t0000', 'decentralized-n02-t0000']
"""

from __future__ import annotations

from fleetlight.experiments.plan import (
    SEED_RULE,
    SweepPlan,
    TrialSpec,
    parse_modes,
    parse_robot_counts,
    trial_seed,
)
from fleetlight.experiments.report import ReportError, ReportPaths, write_report
from fleetlight.experiments.runner import (
    ClusterError,
    DaskBackend,
    ProcessBackend,
    RunnerError,
    SerialBackend,
    SweepSummary,
    TrialOutcome,
    run_sweep,
    simulate,
)
from fleetlight.experiments.store import ResultStore, StoreError, StoreMismatch
from fleetlight.experiments.tables import load_tables

__all__ = [
    "SEED_RULE",
    "ClusterError",
    "DaskBackend",
    "ProcessBackend",
    "ReportError",
    "ReportPaths",
    "ResultStore",
    "RunnerError",
    "SerialBackend",
    "StoreError",
    "StoreMismatch",
    "SweepPlan",
    "SweepSummary",
    "TrialOutcome",
    "TrialSpec",
    "load_tables",
    "parse_modes",
    "parse_robot_counts",
    "run_sweep",
    "simulate",
    "trial_seed",
    "write_report",
]
