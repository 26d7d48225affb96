"""The report: files written from sweeps of one, two and three systems; what it covers;
success-rate intervals inside 0-100%."""

from __future__ import annotations

import math
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fleetlight.configfile import RunConfig
from fleetlight.experiments import (
    HYBRID_PAPER,
    HYBRID_PRECEDENCE,
    ReportError,
    ResultStore,
    SerialBackend,
    StoreError,
    SweepPlan,
    run_sweep,
    write_report,
)
from fleetlight.experiments.summary import compare, summarise
from fleetlight.experiments.tables import load_tables

from .observers import StopAfter

DOCS = Path(__file__).resolve().parents[2] / "docs" / "results" / "paper-protocol"
FAST = 200
"""Bootstrap resamples in these tests (the report's default is 10,000)."""


def test_summary_and_comparison_of_a_sweep(finished_sweep: Path) -> None:
    trials, robots = load_tables(ResultStore.existing(finished_sweep))
    summary = summarise(trials)
    assert sorted(zip(summary["system"], summary["n_robots"], strict=True)) == [
        ("decentralized", 2),
        ("decentralized", 3),
        ("hybrid-paper", 2),
        ("hybrid-paper", 3),
    ]
    assert (summary["trials"] == 2).all()
    comp = compare(trials, robots, a="hybrid-paper", b="decentralized", resamples=FAST)
    assert list(comp["n_robots"]) == [2, 3]
    assert list(comp["robots_paired"]) == [4, 6]  # 2 trials x n robots, paired by (seed, robot)
    assert all(0.0 <= p <= 1.0 for p in comp["mcnemar_p"])
    assert not any(math.isnan(x) for x in comp["d_success_rate"])


def rate_trials(rates: list[float], n_robots: int = 5) -> pd.DataFrame:
    return pd.DataFrame(
        {
            "system": "hybrid-paper",
            "n_robots": n_robots,
            "trial": range(len(rates)),
            "success_rate": rates,
            "n_reached": [round(r * n_robots) for r in rates],
        }
    )


def test_success_rate_intervals_stay_within_0_and_100_percent() -> None:
    # 49 trials at 100% and one at 0%: a t interval would reach above 100%.
    row = summarise(rate_trials([1.0] * 49 + [0.0])).iloc[0]
    assert row["success_rate_mean"] == pytest.approx(98.0)
    assert 0.0 <= row["success_rate_low"] < 98.0 < row["success_rate_high"] <= 100.0


def test_an_all_successful_point_has_an_interval_below_100_percent() -> None:
    row = summarise(rate_trials([1.0] * 10)).iloc[0]
    assert row["success_rate_high"] == 100.0
    assert row["success_rate_low"] < 100.0


@pytest.mark.slow
def test_report_writes_figures_tables_and_markdown(finished_sweep: Path, tmp_path: Path) -> None:
    paths = write_report(finished_sweep, tmp_path / "report", resamples=FAST)
    names = {p.name for p in paths.out_dir.iterdir()}
    for stem in ("success_rate", "speed", "replans", "stop_time"):
        assert {f"{stem}.png", f"{stem}.svg"} <= names
        assert (paths.out_dir / f"{stem}.png").stat().st_size > 1000
    assert {"summary.csv", "comparison.csv", "collisions.csv", "claims.csv"} <= names
    md = paths.markdown.read_text()
    assert "96%" in md
    assert "81%" in md
    assert "McNemar" in md
    assert "bootstrap" in md
    assert "![success_rate](success_rate.png)" in md
    assert "trials 0-1 of every system and robot count (2 per system and robot count)" in md


@pytest.mark.slow
def test_report_tables_count_contacts_by_kind(finished_sweep: Path, tmp_path: Path) -> None:
    paths = write_report(finished_sweep, tmp_path / "report", resamples=FAST)
    collisions = pd.read_csv(paths.out_dir / "collisions.csv")
    assert {"robot_collisions", "obstacle_collisions"} <= set(collisions.columns)
    md = paths.markdown.read_text()
    assert "| Robot-robot contacts | Robot-obstacle contacts |" in md


@pytest.mark.slow
def test_report_of_three_systems_compares_precedence_with_both(
    study_sweep: Path, tmp_path: Path
) -> None:
    paths = write_report(study_sweep, tmp_path / "report", resamples=FAST)
    comp = pd.read_csv(paths.out_dir / "comparison.csv")
    assert sorted(set(zip(comp["a"], comp["b"], strict=True))) == [
        ("hybrid-paper", "decentralized"),
        ("hybrid-precedence", "decentralized"),
        ("hybrid-precedence", "hybrid-paper"),
    ]
    md = paths.markdown.read_text()
    assert "## The precedence policy beside both others" in md
    assert "### hybrid-precedence against hybrid-paper" in md
    assert "### hybrid-precedence against decentralized" in md
    for column in ("STOP s per robot", "Largest zone: mean (max)", "Coordinator deadlocks"):
        assert column in md
    summary = pd.read_csv(paths.out_dir / "summary.csv")
    assert set(summary["system"]) == {"hybrid-paper", "hybrid-precedence", "decentralized"}


@pytest.mark.slow
def test_the_papers_claims_compare_only_the_papers_systems(
    study_sweep: Path, finished_sweep: Path, tmp_path: Path
) -> None:
    three = write_report(study_sweep, tmp_path / "three", resamples=FAST)
    two = write_report(finished_sweep, tmp_path / "two", resamples=FAST)
    # Same seeds, config and trials of the paper's systems: the claims cannot differ.
    a = pd.read_csv(three.out_dir / "claims.csv")
    b = pd.read_csv(two.out_dir / "claims.csv")
    pd.testing.assert_frame_equal(a, b)


@pytest.mark.slow
def test_report_of_one_system_says_what_it_covers(tmp_path: Path, tiny_config: RunConfig) -> None:
    out = tmp_path / "safety"
    plan = SweepPlan(robot_counts=(1, 2), trials=3, systems=(HYBRID_PRECEDENCE,))
    run_sweep(out, plan, tiny_config, backend=SerialBackend())
    paths = write_report(out, resamples=FAST)
    md = paths.markdown.read_text()
    assert "This report covers 6 simulations" in md
    assert "systems hybrid-precedence; robot counts 1-2; trials 0-2" in md
    assert "**One system only** (hybrid-precedence)" in md
    assert "Not tested: the paper's claims compare hybrid-paper with decentralized" in md
    assert "## Safety: contacts" in md
    assert "- **hybrid-precedence**: 6 runs at 1-2 robots" in md


@pytest.mark.slow
def test_report_of_an_interrupted_sweep_says_it_is_incomplete_and_unpaired(
    tmp_path: Path, tiny_plan: SweepPlan, tiny_config: RunConfig
) -> None:
    out = tmp_path / "cut"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(out, tiny_plan, tiny_config, backend=SerialBackend(), observer=StopAfter(3))
    paths = write_report(out, resamples=FAST)
    assert len(paths.coverage.missing) == 5
    assert paths.coverage.unpaired == 1  # the third trial's partner never ran
    md = paths.markdown.read_text()
    assert "**Incomplete design:** 5 of the 8 planned trials are missing" in md
    assert "**Unpaired trials:** 1 trials have no partner" in md


@pytest.mark.slow
def test_report_for_a_plan_covers_only_its_trials(finished_sweep: Path, tmp_path: Path) -> None:
    smaller = SweepPlan(robot_counts=(2, 3), trials=1, base_seed=7)
    paths = write_report(finished_sweep, tmp_path / "report", plan=smaller, resamples=FAST)
    assert paths.coverage.n_trials == 4
    assert paths.coverage.outside == 4
    md = paths.markdown.read_text()
    assert "This report covers 4 simulations (the trials of this command)" in md
    assert "holds 4 more trials that this report leaves out" in md


def test_a_complete_paired_sweep_gets_no_design_warning(finished_sweep: Path) -> None:
    trials, _ = load_tables(ResultStore.existing(finished_sweep))
    from fleetlight.experiments.coverage import coverage

    cov = coverage(trials, planned=SweepPlan(robot_counts=(2, 3), trials=2, base_seed=7).keys())
    assert cov.complete
    assert cov.warnings() == []


@pytest.mark.slow
def test_the_committed_paper_protocol_results_still_report(tmp_path: Path) -> None:
    copy = tmp_path / "paper-protocol"
    shutil.copytree(DOCS, copy)
    paths = write_report(copy, resamples=FAST)
    assert paths.coverage.n_trials == 1500
    assert paths.coverage.complete
    claims = pd.read_csv(paths.out_dir / "claims.csv").set_index("claim")
    # the verdict follows its own evidence: "ratio R (counted as widening from 1.2)"
    ratio = float(re.search(r"ratio ([0-9.]+)", claims.loc["erratic", "ours"]).group(1))
    assert claims.loc["erratic", "verdict"] == ("agrees" if ratio >= 1.2 else "differs")
    summary = pd.read_csv(paths.out_dir / "summary.csv")
    assert set(summary["system"]) == {HYBRID_PAPER.name, "hybrid-precedence", "decentralized"}
    assert (summary["success_rate_high"] <= 100.0).all()
    assert np.isfinite(summary["stop_time_mean"]).all()


def test_report_of_a_directory_without_trials_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(StoreError, match="not a fleetlight results directory"):
        write_report(tmp_path)


def test_report_of_an_empty_sweep_is_an_error(tmp_path: Path) -> None:
    ResultStore.open(tmp_path / "empty", RunConfig(), 0)
    with pytest.raises(ReportError, match="no finished trials"):
        write_report(tmp_path / "empty")
