"""A whole trial as an animated GIF (matplotlib's Pillow writer), from captured frames."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from matplotlib.animation import PillowWriter

from fleetlight.sim.world import World
from fleetlight.viz.figures import new_figure
from fleetlight.viz.frames import Frame
from fleetlight.viz.snapshots import draw_frame, robot_colours

__all__ = ["write_gif"]


def write_gif(
    path: Path,
    world: World,
    frames: Sequence[Frame],
    *,
    fps: int = 10,
    size: float = 4.0,
    dpi: int = 80,
    caption: str = "",
) -> Path:
    """Write ``frames`` to ``path`` as a GIF, ``fps`` frames per second of ``size`` inches.

    Frames are drawn one at a time into the writer, so memory holds the encoded images only.
    The defaults (4 in at 80 dpi: 320 x 320 pixels) keep a 135 s trial recorded every 5th step
    (270 frames) at a few megabytes.
    """
    if not frames:
        raise ValueError("no frames to animate")
    if fps < 1:
        raise ValueError(f"fps must be >= 1, got {fps}")
    fig = new_figure(size, size, dpi=dpi)
    ax = fig.add_subplot()
    colours = robot_colours(len(frames[0].robots))
    writer = PillowWriter(fps=fps)
    with writer.saving(fig, str(path), dpi=dpi):
        for frame in frames:
            ax.clear()
            label = f"t = {frame.t:5.1f} s"
            draw_frame(ax, world, frame, colours, title=f"{caption}  {label}" if caption else label)
            writer.grab_frame()
    return path
