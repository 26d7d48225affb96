"""The same sweep on a real Dask cluster (two worker processes on 127.0.0.1) as locally."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from fleetlight.configfile import RunConfig
from fleetlight.experiments import (
    ClusterError,
    DaskBackend,
    ResultStore,
    SweepPlan,
    load_tables,
    run_sweep,
)

distributed = pytest.importorskip("distributed", reason="needs the 'cluster' extra")


def tables(out: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    trials, robots = load_tables(ResultStore.existing(out))
    return trials.drop(columns=["wall_time"]), robots


@pytest.mark.slow
@pytest.mark.cluster
@pytest.mark.timeout(180)
def test_dask_cluster_sweep_equals_the_local_sweep(
    tmp_path: Path, finished_sweep: Path, tiny_plan: SweepPlan, tiny_config: RunConfig
) -> None:
    with (
        distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        ) as cluster,
    ):
        out = tmp_path / "cluster"
        backend = DaskBackend(address=cluster.scheduler_address, connect_timeout=30.0)
        summary = run_sweep(out, tiny_plan, tiny_config, backend=backend)
    assert summary.ran == summary.total == 8
    assert not summary.failures
    cluster_trials, cluster_robots = tables(out)
    local_trials, local_robots = tables(finished_sweep)
    pd.testing.assert_frame_equal(cluster_trials, local_trials)
    pd.testing.assert_frame_equal(cluster_robots, local_robots)


@pytest.mark.slow
@pytest.mark.cluster
@pytest.mark.timeout(60)
def test_unreachable_scheduler_is_a_cluster_error(
    tmp_path: Path, tiny_plan: SweepPlan, tiny_config: RunConfig
) -> None:
    # A port nothing listens on, on loopback: the connection is refused at once.
    backend = DaskBackend(address="tcp://127.0.0.1:9", connect_timeout=2.0)
    with pytest.raises(ClusterError, match="cannot connect to the Dask scheduler"):
        run_sweep(tmp_path / "out", tiny_plan, tiny_config, backend=backend)
