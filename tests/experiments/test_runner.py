"""Sweeps: files written, resumed after an interruption, paired, the same on every backend."""

from __future__ import annotations

import dataclasses
import json
import shutil
import sys
from pathlib import Path

import pandas as pd
import pytest

from fleetlight.configfile import RunConfig
from fleetlight.experiments import (
    DECENTRALIZED,
    HYBRID_PAPER,
    HYBRID_PRECEDENCE,
    STUDY_SYSTEMS,
    PreflightError,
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
from fleetlight.experiments.store import config_fingerprint, sweep_config
from fleetlight.sim.config import SimConfig
from fleetlight.sim.results import TrialResult

from .observers import StopAfter

# Per-run measurements that legitimately differ between two runs of the same trials.
VOLATILE = ["wall_time"]


def trials_of(out: Path) -> pd.DataFrame:
    trials, _ = load_tables(ResultStore.existing(out))
    return trials.drop(columns=VOLATILE).sort_values("key").reset_index(drop=True)


def test_sweep_writes_manifest_trial_files_and_tables(
    finished_sweep: Path, tiny_plan: SweepPlan, tiny_config: RunConfig
) -> None:
    keys = {s.key for s in tiny_plan.specs()}
    assert {p.stem for p in (finished_sweep / "trials").glob("*.json")} == keys
    for name in ("trials", "robots"):
        assert (finished_sweep / f"{name}.parquet").stat().st_size > 0
        assert (finished_sweep / f"{name}.csv").stat().st_size > 0
    manifest = json.loads((finished_sweep / "manifest.json").read_text())
    assert manifest["config"] == sweep_config(tiny_config)
    assert manifest["config_hash"] == config_fingerprint(tiny_config)
    assert manifest["base_seed"] == tiny_plan.base_seed
    assert manifest["runs"][-1]["status"] == "complete"
    assert manifest["runs"][-1]["version"]
    assert manifest["runs"][-1]["git_rev"]
    trials = pd.read_parquet(finished_sweep / "trials.parquet")
    assert len(trials) == len(keys)
    for col in ("success_rate", "collisions", "replans", "mean_speed", "seed", "mode", "version"):
        assert col in trials
    assert set(trials["config_hash"]) == {config_fingerprint(tiny_config)}
    robots = pd.read_parquet(finished_sweep / "robots.parquet")
    assert len(robots) == sum(s.n_robots for s in tiny_plan.specs())


def test_trial_records_match_a_direct_run(finished_sweep: Path, tiny_config: RunConfig) -> None:
    record = json.loads((finished_sweep / "trials" / "hybrid-paper-n03-t0001.json").read_text())
    assert (record["system"], record["mode"], record["policy"]) == (
        "hybrid-paper",
        "hybrid",
        "paper",
    )
    spec = TrialSpec(n_robots=3, trial=1, system=HYBRID_PAPER, seed=record["seed"])
    direct = simulate(spec, tiny_config)
    assert record["summary"]["success_rate"] == direct.success_rate
    assert record["summary"]["replans"] == direct.replans
    assert record["summary"]["steps"] == direct.steps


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


@pytest.mark.slow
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
        "hybrid-paper-n03-t0000",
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


def test_the_manifest_records_the_systems_run(finished_sweep: Path) -> None:
    manifest = json.loads((finished_sweep / "manifest.json").read_text())
    assert manifest["systems"] == ["hybrid-paper", "decentralized"]
    assert manifest["runs"][-1]["plan"]["systems"] == ["hybrid-paper", "decentralized"]
    assert "policy" not in manifest["config"]["coordinator"]


def test_another_system_joins_a_directory_and_runs_only_its_trials(
    tmp_path: Path, tiny_config: RunConfig
) -> None:
    out = tmp_path / "grow"
    first = SweepPlan(robot_counts=(2,), trials=2, systems=(HYBRID_PAPER,))
    run_sweep(out, first, tiny_config, backend=SerialBackend())
    both = SweepPlan(robot_counts=(2,), trials=2, systems=(HYBRID_PAPER, DECENTRALIZED))
    summary = run_sweep(out, both, tiny_config, backend=SerialBackend())
    assert (summary.skipped, summary.ran) == (2, 2)
    assert json.loads((out / "manifest.json").read_text())["systems"] == [
        "hybrid-paper",
        "decentralized",
    ]


def test_the_config_policy_is_not_part_of_a_sweeps_config(
    tmp_path: Path, tiny_config: RunConfig
) -> None:
    out = tmp_path / "sweep"
    plan = SweepPlan(robot_counts=(1,), trials=1, systems=(DECENTRALIZED,))
    run_sweep(out, plan, tiny_config, backend=SerialBackend())
    other = dataclasses.replace(
        tiny_config, coordinator=dataclasses.replace(tiny_config.coordinator, policy="precedence")
    )
    assert run_sweep(out, plan, other, backend=SerialBackend()).skipped == 1


def legacy_copy(src: Path, dst: Path) -> Path:
    """``src`` as a sweep written before systems had policies would have left it."""
    shutil.copytree(src, dst)
    for p in (dst / "trials").glob("hybrid-paper-*.json"):
        record = json.loads(p.read_text())
        for k in ("system", "policy"):
            record.pop(k)
        record["key"] = record["key"].replace("hybrid-paper-", "hybrid-")
        (dst / "trials" / f"{record['key']}.json").write_text(json.dumps(record))
        p.unlink()
    manifest = json.loads((dst / "manifest.json").read_text())
    manifest.pop("systems")
    for run in manifest["runs"]:
        run["plan"].pop("systems")
    (dst / "manifest.json").write_text(json.dumps(manifest))
    return dst


def test_a_legacy_sweep_reads_as_the_papers_systems(tmp_path: Path, finished_sweep: Path) -> None:
    legacy = legacy_copy(finished_sweep, tmp_path / "legacy")
    assert (legacy / "trials" / "hybrid-n03-t0001.json").is_file()
    pd.testing.assert_frame_equal(trials_of(legacy), trials_of(finished_sweep))


def test_a_legacy_sweep_resumes_without_rerunning_its_trials(
    tmp_path: Path, finished_sweep: Path, tiny_plan: SweepPlan, tiny_config: RunConfig
) -> None:
    legacy = legacy_copy(finished_sweep, tmp_path / "legacy")
    summary = run_sweep(legacy, tiny_plan, tiny_config, backend=SerialBackend())
    assert (summary.skipped, summary.ran) == (8, 0)


def test_published_tables_without_trial_records_still_load(
    tmp_path: Path, finished_sweep: Path
) -> None:
    published = tmp_path / "published"
    shutil.copytree(finished_sweep, published)
    shutil.rmtree(published / "trials")
    trials, robots = load_tables(ResultStore.existing(published))
    assert len(trials) == 8
    assert set(trials["system"]) == {"hybrid-paper", "decentralized"}
    assert len(robots) == 2 * 2 * (2 + 3)


def test_a_plan_that_cannot_run_is_refused_before_anything_is_written(
    tmp_path: Path, tiny_config: RunConfig
) -> None:
    out = tmp_path / "never"
    crowded = SweepPlan(robot_counts=(400,), trials=1)
    with pytest.raises(PreflightError, match="cannot run 400 robots"):
        run_sweep(out, crowded, tiny_config, backend=SerialBackend())
    assert not out.exists()


def test_a_tiny_sweep_of_the_three_systems_runs_each_policy(
    tmp_path: Path, tiny_config: RunConfig
) -> None:
    out = tmp_path / "study"
    plan = SweepPlan(robot_counts=(2, 3), trials=2, systems=STUDY_SYSTEMS, base_seed=7)
    summary = run_sweep(out, plan, tiny_config, backend=SerialBackend())
    assert summary.failures == ()
    trials = trials_of(out)
    assert trials.groupby("system").size().to_dict() == {
        "decentralized": 4,
        "hybrid-paper": 4,
        "hybrid-precedence": 4,
    }
    precedence = trials[trials["system"] == HYBRID_PRECEDENCE.name]
    assert set(precedence["policy"]) == {"precedence"}
    record = json.loads((out / "trials" / "hybrid-precedence-n03-t0001.json").read_text())
    assert record["summary"]["policy"] == "precedence"


def test_a_broken_pool_in_a_script_without_a_main_guard_says_what_to_do(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import types

    from fleetlight.experiments.runner import _guard_hint

    script = tmp_path / "sweep.py"
    script.write_text("run_sweep(...)\n")
    main = types.ModuleType("__main__")
    main.__file__ = str(script)
    monkeypatch.setitem(sys.modules, "__main__", main)
    assert 'if __name__ == "__main__":' in _guard_hint()
    script.write_text('if __name__ == "__main__":\n    run_sweep(...)\n')
    assert _guard_hint() == ""
