"""Figures are written: the paper's metric plots, Fig. 3-style snapshots, the GIF."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
from PIL import Image

from fleetlight.configfile import RunConfig
from fleetlight.experiments.single import run_observed
from fleetlight.sim import Mode, Scenario, SimConfig, run
from fleetlight.viz.animation import write_gif
from fleetlight.viz.figures import metric_figure, save_figure
from fleetlight.viz.frames import AnimationRecorder, SnapshotRecorder
from fleetlight.viz.snapshots import write_snapshots

SHORT = RunConfig(sim=SimConfig(timeout=4.0))
TIMES = (0.0, 1.0, 2.0, 3.0, 4.0, 5.0)  # the last one after the 4 s timeout


def summary_frame() -> pd.DataFrame:
    rows = []
    for mode, base in (("hybrid", 95.0), ("decentralized", 85.0)):
        for n in (1, 2, 3):
            m = base - 3 * n
            rows.append(
                {
                    "mode": mode,
                    "n_robots": n,
                    "trials": 5,
                    "success_rate_mean": m,
                    "success_rate_low": m - 4,
                    "success_rate_high": min(m + 4, 104.0),  # clipped to 100 when drawn
                }
            )
    return pd.DataFrame(rows)


def test_metric_figure_writes_png_and_svg(tmp_path: Path) -> None:
    fig = metric_figure(
        summary_frame(),
        name="success_rate",
        label="Success rate (%)",
        title="t",
        bounds=(0.0, 100.0),
        reference={Mode.HYBRID: [(2, 96.0)]},
    )
    png, svg = save_figure(fig, tmp_path / "success")
    assert png.suffix == ".png"
    assert svg.suffix == ".svg"
    assert png.stat().st_size > 1000
    assert svg.read_text().lstrip().startswith("<?xml")
    with Image.open(png) as im:
        assert im.width > 400


def test_recorders_capture_requested_times_from_one_run() -> None:
    scenario = Scenario.paper(3, seed=2, config=SHORT.sim)
    snap, anim = SnapshotRecorder(TIMES), AnimationRecorder(every=10)
    result = run_observed(scenario, Mode.HYBRID, SHORT, [snap, anim])
    assert [round(f.t, 6) for f in snap.frames[:5]] == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert snap.frames[5].final  # after the timeout: the last frame stands in
    assert [f.step for f in anim.frames] == [0, 10, 20, 30, 40]
    assert all(len(f.robots) == 3 for f in anim.frames)
    # Observing does not change the trial.
    direct = run(scenario, Mode.HYBRID, coordinator_config=SHORT.coordinator)
    assert result.robots == direct.robots


def test_snapshots_and_gif_are_written(tmp_path: Path) -> None:
    scenario = Scenario.paper(4, seed=5, config=SHORT.sim)
    snap, anim = SnapshotRecorder(TIMES), AnimationRecorder(every=8)
    run_observed(scenario, Mode.HYBRID, SHORT, [snap, anim])
    png = write_snapshots(tmp_path / "snap.png", scenario.world, snap.frames, snap.times)
    with Image.open(png) as im:
        assert im.width > im.height > 500  # 2 rows x 3 columns
    gif = write_gif(tmp_path / "trial.gif", scenario.world, anim.frames, fps=5)
    with Image.open(gif) as im:
        assert im.format == "GIF"
        assert im.n_frames == len(anim.frames)


def test_snapshot_times_must_ascend() -> None:
    with pytest.raises(ValueError, match="ascending"):
        SnapshotRecorder((4.0, 0.0))
