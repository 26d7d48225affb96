"""Sweeps: files written, resumed after an interruption, paired, the same on every backend."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from fleetlight.configfile import RunConfig
from fleetlight.experiments import (
    ProcessBackend,
    ResultStore,
    SerialBackend,
    StoreError,
    StoreMismatch,
    SweepPlan,
    TrialSpec,
    load_tables,
    run_sweep,
    simulate,
)
from fleetlight.experiments.runner import TrialOutcome
from fleetlight.sim.config import SimConfig
from fleetlight.sim.results import TrialResult

# Per-run measurements that legitimately differ between two runs of the same trials.
VOLATILE = ["wall_time"]


def trials_of(out: Path) -> pd.DataFrame:
    trials, _ = load_tables(ResultStore.existing(out))
    return trials.drop(columns=VOLATILE).sort_values("key").reset_index(drop=True)


class StopAfter:
    """An observer that interrupts the sweep after ``k`` finished trials, like Ctrl-C."""

    def __init__(self, k: int) -> None:
        self.k = k
        self.seen = 0

    def start(self, *, total: int, done: int) -> None:
        pass

    def advance(self, outcome: TrialOutcome) -> None:
        self.seen += 1
        if self.seen == self.k:
            raise KeyboardInterrupt


def test_sweep_writes_manifest_trial_files_and_tables(
    finished_sweep: Path, tiny_plan: SweepPlan, tiny_config: RunConfig
) -> None:
    keys = {s.key for s in tiny_plan.specs()}
    assert {p.stem for p in (finished_sweep / "trials").glob("*.json")} == keys
    for name in ("trials", "robots"):
        assert (finished_sweep / f"{name}.parquet").stat().st_size > 0
        assert (finished_sweep / f"{name}.csv").stat().st_size > 0
    manifest = json.loads((finished_sweep / "manifest.json").read_text())
    assert manifest["config"] == tiny_config.to_dict()
    assert manifest["config_hash"] == tiny_config.fingerprint()
    assert manifest["base_seed"] == tiny_plan.base_seed
    assert manifest["runs"][-1]["status"] == "complete"
    assert manifest["runs"][-1]["version"]
    assert manifest["runs"][-1]["git_rev"]
    trials = pd.read_parquet(finished_sweep / "trials.parquet")
    assert len(trials) == len(keys)
    for col in ("success_rate", "collisions", "replans", "mean_speed", "seed", "mode", "version"):
        assert col in trials
    assert set(trials["config_hash"]) == {tiny_config.fingerprint()}
    robots = pd.read_parquet(finished_sweep / "robots.parquet")
    assert len(robots) == sum(s.n_robots for s in tiny_plan.specs())


def test_trial_records_match_a_direct_run(finished_sweep: Path, tiny_config: RunConfig) -> None:
    record = json.loads((finished_sweep / "trials" / "hybrid-n03-t0001.json").read_text())
    spec = TrialSpec(n_robots=3, trial=1, mode=record_mode(record), seed=record["seed"])
    direct = simulate(spec, tiny_config)
    assert record["summary"]["success_rate"] == direct.success_rate
    assert record["summary"]["replans"] == direct.replans
    assert record["summary"]["steps"] == direct.steps


def record_mode(record: dict[str, object]) -> object:
    from fleetlight.sim.results import Mode

    return Mode.parse(str(record["mode"]))


def test_both_modes_get_the_same_starts_goals_and_patience(finished_sweep: Path) -> None:
    _, robots = load_tables(ResultStore.existing(finished_sweep))
    cols = ["start_x", "start_y", "start_theta", "goal_x", "goal_y", "patience"]
    keys = ["n_robots", "trial", "seed", "robot"]
    h = robots[robots["mode"] == "hybrid"].set_index(keys)[cols].sort_index()
    d = robots[robots["mode"] == "decentralized"].set_index(keys)[cols].sort_index()
    assert len(h) == len(d) > 0
    pd.testing.assert_frame_equal(h, d)
    assert h[["start_x", "goal_x"]].notna().all().all()


def test_interrupted_sweep_resumes_to_exactly_the_uninterrupted_trials(
    tmp_path: Path, finished_sweep: Path, tiny_plan: SweepPlan, tiny_config: RunConfig
) -> None:
    out = tmp_path / "resumed"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(out, tiny_plan, tiny_config, backend=SerialBackend(), observer=StopAfter(3))
    assert len(list((out / "trials").glob("*.json"))) == 3
    assert not list(out.rglob(".tmp-*"))
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["runs"][-1]["status"] == "interrupted"

    summary = run_sweep(out, tiny_plan, tiny_config, backend=SerialBackend())
    assert (summary.skipped, summary.ran, summary.total) == (3, 5, 8)
    pd.testing.assert_frame_equal(trials_of(out), trials_of(finished_sweep))


def test_process_pool_interrupted_then_resumed_equals_serial(
    tmp_path: Path, finished_sweep: Path, tiny_plan: SweepPlan, tiny_config: RunConfig
) -> None:
    out = tmp_path / "pool"
    backend = ProcessBackend(jobs=2)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(out, tiny_plan, tiny_config, backend=backend, observer=StopAfter(2), chunk_size=1)
    done = len(list((out / "trials").glob("*.json")))
    assert 2 <= done < 8
    summary = run_sweep(out, tiny_plan, tiny_config, backend=backend, chunk_size=2)
    assert summary.skipped == done
    assert summary.ran == 8 - done
    pd.testing.assert_frame_equal(trials_of(out), trials_of(finished_sweep))


def test_rerun_with_another_config_is_refused(
    tmp_path: Path, tiny_plan: SweepPlan, tiny_config: RunConfig
) -> None:
    out = tmp_path / "sweep"
    small = SweepPlan(robot_counts=(2,), trials=1, base_seed=tiny_plan.base_seed)
    run_sweep(out, small, tiny_config, backend=SerialBackend())
    other = RunConfig(sim=SimConfig(timeout=3.0))
    with pytest.raises(StoreMismatch, match=r"different config \(differs in: timeout\)"):
        run_sweep(out, small, other, backend=SerialBackend())
    reseeded = SweepPlan(robot_counts=(2,), trials=1, base_seed=99)
    with pytest.raises(StoreMismatch, match="base seed"):
        run_sweep(out, reseeded, tiny_config, backend=SerialBackend())


def test_extending_a_sweep_runs_only_the_new_trials(tmp_path: Path, tiny_config: RunConfig) -> None:
    out = tmp_path / "grow"
    run_sweep(out, SweepPlan(robot_counts=(2,), trials=1), tiny_config, backend=SerialBackend())
    summary = run_sweep(
        out, SweepPlan(robot_counts=(2,), trials=2), tiny_config, backend=SerialBackend()
    )
    assert (summary.skipped, summary.ran) == (2, 2)
    assert len(trials_of(out)) == 4


def test_directory_with_foreign_files_is_refused(tmp_path: Path, tiny_config: RunConfig) -> None:
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(StoreError, match="not a fleetlight results directory"):
        run_sweep(
            tmp_path, SweepPlan(robot_counts=(1,), trials=1), tiny_config, backend=SerialBackend()
        )


def test_directory_that_cannot_be_created_is_refused(
    tmp_path: Path, tiny_config: RunConfig
) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(StoreError, match="cannot create results directory"):
        run_sweep(
            blocker / "out",
            SweepPlan(robot_counts=(1,), trials=1),
            tiny_config,
            backend=SerialBackend(),
        )


def failing_on_three_robots(spec: TrialSpec, config: RunConfig) -> TrialResult:
    """A trial function for the test below: module level, so worker processes could import it."""
    if spec.n_robots == 3 and spec.trial == 0:
        raise ValueError("boom")
    return simulate(spec, config)


def test_failed_trials_are_reported_not_stored_and_retried(
    tmp_path: Path, tiny_plan: SweepPlan, tiny_config: RunConfig
) -> None:
    out = tmp_path / "failing"
    summary = run_sweep(
        out, tiny_plan, tiny_config, backend=SerialBackend(), trial_fn=failing_on_three_robots
    )
    assert sorted(f.spec.key for f in summary.failures) == [
        "decentralized-n03-t0000",
        "hybrid-n03-t0000",
    ]
    assert all(f.error == "ValueError: boom" for f in summary.failures)
    assert summary.ran == 6
    assert json.loads((out / "manifest.json").read_text())["runs"][-1]["status"] == "failed"
    retry = run_sweep(out, tiny_plan, tiny_config, backend=SerialBackend())
    assert (retry.skipped, retry.ran, retry.failures) == (6, 2, ())


def test_atomic_writes_get_ordinary_file_permissions(tmp_path: Path) -> None:
    import os
    import stat

    from fleetlight.experiments.store import atomic_write_text

    target = tmp_path / "x.json"
    atomic_write_text(target, "{}")
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(target.stat().st_mode) == 0o666 & ~mask
