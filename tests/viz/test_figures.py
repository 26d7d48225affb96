"""Figures are written: the paper's metric plots, Fig. 3-style snapshots, the GIF."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
from matplotlib.figure import Figure
from PIL import Image

from fleetlight.configfile import RunConfig
from fleetlight.experiments.single import run_observed
from fleetlight.sim import Mode, Scenario, SimConfig, run
from fleetlight.viz.animation import write_gif
from fleetlight.viz.figures import metric_figure, save_figure
from fleetlight.viz.frames import AnimationRecorder, SnapshotRecorder
from fleetlight.viz.snapshots import snapshot_figure, write_snapshots

SHORT = RunConfig(sim=SimConfig(timeout=4.0))
TIMES = (0.0, 1.0, 2.0, 3.0, 4.0, 5.0)  # the last one after the 4 s timeout


def summary_frame() -> pd.DataFrame:
    rows = []
    for system, base in (("hybrid-paper", 95.0), ("decentralized", 85.0)):
        for n in (1, 2, 3):
            m = base - 3 * n
            rows.append(
                {
                    "system": system,
                    "n_robots": n,
                    "trials": 5,
                    "success_rate_mean": m,
                    "success_rate_low": m - 4,
                    "success_rate_high": min(m + 4, 100.0),
                }
            )
    return pd.DataFrame(rows)


def success_figure() -> Figure:
    return metric_figure(
        summary_frame(),
        name="success_rate",
        label="Success rate (%)",
        title="t",
        band="95% CI (Wilson score, robots pooled)",
        bounds=(0.0, 100.0),
        reference={"hybrid-paper": [(2, 96.0)], "decentralized": [(2, 60.0), (8, 81.0)]},
    )


def test_metric_figure_writes_png_and_svg(tmp_path: Path) -> None:
    fig = success_figure()
    png, svg = save_figure(fig, tmp_path / "success")
    assert png.suffix == ".png"
    assert svg.suffix == ".svg"
    assert png.stat().st_size > 1000
    assert svg.read_text().lstrip().startswith("<?xml")
    with Image.open(png) as im:
        assert im.width > 400


def legend_texts(fig: Figure) -> list[str]:
    return [t.get_text() for legend in fig.legends for t in legend.get_texts()]


def test_the_figure_legend_says_what_the_band_is() -> None:
    assert "shaded: 95% CI (Wilson score, robots pooled)" in legend_texts(success_figure())


def test_the_legend_sits_outside_the_axes() -> None:
    fig = success_figure()
    assert fig.legends
    assert fig.axes[0].get_legend() is None


def test_the_paper_markers_have_room_inside_the_axes() -> None:
    ax = success_figure().axes[0]
    low, high = ax.get_ylim()
    assert low < 60.0 - 1.0  # the lowest marker is not on the edge
    assert high > 96.0


def test_reference_points_at_counts_not_shown_are_left_out() -> None:
    labels = legend_texts(success_figure())
    assert "Decentralized, paper (reported)" in labels  # its point at 2 robots is drawn
    ax = success_figure().axes[0]
    xs = [x for line in ax.get_lines() for x in line.get_xdata()]
    assert 8 not in xs


def test_every_system_gets_its_own_line() -> None:
    df = summary_frame()
    df = pd.concat([df, df[df["system"] == "hybrid-paper"].assign(system="hybrid-precedence")])
    fig = metric_figure(df, name="success_rate", label="%", title="t")
    labels = legend_texts(fig)
    for text in ("Hybrid (paper's policy)", "Hybrid (precedence policy)", "Decentralized"):
        assert any(label.startswith(text) for label in labels)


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


@pytest.mark.slow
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
        assert im.width >= 640


def test_snapshots_have_a_legend_for_zones_and_stop() -> None:
    scenario = Scenario.paper(2, seed=5, config=SHORT.sim)
    snap = SnapshotRecorder((0.0,))
    run_observed(scenario, Mode.HYBRID, SHORT, [snap])
    fig = snapshot_figure(scenario.world, snap.frames, snap.times, columns=1)
    labels = legend_texts(fig)
    for text in ("zone, empty", "zone, a robot inside", "zone's stop area", "robot told STOP"):
        assert text in labels


def test_snapshot_times_must_ascend() -> None:
    with pytest.raises(ValueError, match="ascending"):
        SnapshotRecorder((4.0, 0.0))
