"""The report: files written from a sweep; claims checked against hand-made summaries."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd
import pytest

from fleetlight.experiments import ReportError, ResultStore, StoreError, write_report
from fleetlight.experiments.claims import Verdict, check_claims
from fleetlight.experiments.summary import compare, summarise
from fleetlight.experiments.tables import load_tables

NS = list(range(1, 11))
# Numbers shaped like the paper's: Hybrid above from 2 robots, 96 vs 81 at 8 (widest gap),
# Hybrid >= 90 up to 8, 4x replans at 8, Hybrid faster below 5 robots, no collisions.
PAPERLIKE = {
    "hybrid": {
        "success": [100, 99, 98, 97, 96, 95, 94, 96, 88, 85],
        "speed": [20, 19, 18, 17, 14, 13, 12, 11, 10, 9],
        "replans": [0, 0.1, 0.2, 0.3, 0.5, 0.6, 0.8, 1.0, 1.5, 2.0],
        "ci": [1, 2, 2, 2, 3, 3, 3, 3, 8, 9],
    },
    "decentralized": {
        "success": [100, 97, 95, 92, 90, 88, 85, 81, 80, 79],
        "speed": [20, 18, 17, 16, 15, 14, 13, 12, 11, 10],
        "replans": [0, 0.5, 0.9, 1.5, 2.0, 2.6, 3.2, 4.0, 4.5, 5.0],
        "ci": [1, 2, 2, 3, 3, 3, 4, 4, 4, 4],
    },
}


def frames(data: dict[str, dict[str, list[float]]]) -> tuple[pd.DataFrame, pd.DataFrame]:
    rows = []
    for mode, d in data.items():
        for k, n in enumerate(NS):
            row: dict[str, object] = {"mode": mode, "n_robots": n, "trials": 50}
            for name, key in (
                ("success_rate", "success"),
                ("speed", "speed"),
                ("replans", "replans"),
            ):
                m, h = d[key][k], d["ci"][k] if key == "success" else 0.5
                row |= {f"{name}_mean": m, f"{name}_low": m - h, f"{name}_high": m + h}
            row |= {"collisions": 0, "robot_collisions": 0, "obstacle_collisions": 0}
            row["trials_with_collision"] = 0
            rows.append(row)
    summary = pd.DataFrame(rows)
    comp = []
    for k, n in enumerate(NS):
        row = {"n_robots": n, "pairs": 50}
        for name, key in (("success_rate", "success"), ("speed", "speed"), ("replans", "replans")):
            diff = data["hybrid"][key][k] - data["decentralized"][key][k]
            row |= {f"d_{name}": diff, f"d_{name}_low": diff - 2, f"d_{name}_high": diff + 2}
        comp.append(row)
    return summary, pd.DataFrame(comp)


def verdicts(data: dict[str, dict[str, list[float]]]) -> dict[str, Verdict]:
    return {c.claim_id: c.verdict for c in check_claims(*frames(data))}


def test_paper_like_numbers_agree_with_every_claim() -> None:
    assert set(verdicts(PAPERLIKE).values()) == {Verdict.AGREES}


def test_a_different_result_at_8_robots_is_reported_with_its_size() -> None:
    data = {m: {k: list(v) for k, v in d.items()} for m, d in PAPERLIKE.items()}
    data["hybrid"]["success"][7] = 80.0  # 16 points below the paper's 96%
    claims = {c.claim_id: c for c in check_claims(*frames(data))}
    c = claims["success_8"]
    assert c.verdict is Verdict.DIFFERS  # the gap changed sign: 80 vs 81
    assert "Hybrid -16.0 points" in c.note
    assert "Possible reasons" in c.note
    assert claims["hybrid_floor"].verdict is Verdict.DIFFERS
    assert "by up to 10.0 points" in claims["hybrid_floor"].note
    assert claims["hybrid_above"].verdict is Verdict.PARTLY


def test_collisions_differ_when_any_occurred() -> None:
    summary, comp = frames(PAPERLIKE)
    summary.loc[0, ["collisions", "robot_collisions", "trials_with_collision"]] = [2, 2, 1]
    claim = next(c for c in check_claims(summary, comp) if c.claim_id == "collisions")
    assert claim.verdict is Verdict.DIFFERS
    assert claim.ours.startswith("2 collisions in 1,000 runs")


def test_claims_needing_counts_not_run_are_untested() -> None:
    summary, comp = frames(PAPERLIKE)
    keep = summary["n_robots"] <= 3
    got = {c.claim_id: c.verdict for c in check_claims(summary[keep], comp[comp["n_robots"] <= 3])}
    assert got["success_8"] is Verdict.UNTESTED
    assert got["replans_8"] is Verdict.UNTESTED
    assert got["erratic"] is Verdict.UNTESTED


def test_summary_and_comparison_of_a_sweep(finished_sweep: Path) -> None:
    trials, robots = load_tables(ResultStore.existing(finished_sweep))
    summary = summarise(trials)
    assert sorted(zip(summary["mode"], summary["n_robots"], strict=True)) == [
        ("decentralized", 2),
        ("decentralized", 3),
        ("hybrid", 2),
        ("hybrid", 3),
    ]
    assert (summary["trials"] == 2).all()
    comp = compare(trials, robots, resamples=200)
    assert list(comp["n_robots"]) == [2, 3]
    assert list(comp["robots_paired"]) == [4, 6]  # 2 trials x n robots, paired by (seed, robot)
    assert all(0.0 <= p <= 1.0 for p in comp["mcnemar_p"])
    assert not any(math.isnan(x) for x in comp["d_success_rate"])


def test_report_writes_figures_tables_and_markdown(finished_sweep: Path, tmp_path: Path) -> None:
    paths = write_report(finished_sweep, tmp_path / "report")
    names = {p.name for p in paths.out_dir.iterdir()}
    for stem in ("success_rate", "speed", "replans"):
        assert {f"{stem}.png", f"{stem}.svg"} <= names
        assert (paths.out_dir / f"{stem}.png").stat().st_size > 1000
    assert {"summary.csv", "comparison.csv", "collisions.csv", "claims.csv"} <= names
    md = paths.markdown.read_text()
    assert "96%" in md
    assert "81%" in md
    assert "McNemar" in md
    assert "bootstrap" in md
    assert "![success_rate](success_rate.png)" in md
    assert "2 trials per system and robot count" in md


def test_report_of_a_directory_without_trials_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(StoreError, match="not a fleetlight results directory"):
        write_report(tmp_path)


def test_report_of_an_empty_sweep_is_an_error(tmp_path: Path) -> None:
    from fleetlight.configfile import RunConfig

    ResultStore.open(tmp_path / "empty", RunConfig(), 0)
    with pytest.raises(ReportError, match="no finished trials"):
        write_report(tmp_path / "empty")
