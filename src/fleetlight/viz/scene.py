"""A Foxglove scene drawn with matplotlib: the entities of a recording's
``/fleetlight/scene`` channel (``foxglove.SceneUpdate``) and its ``/fleetlight/map`` grid,
seen from above, as the 3D panel shows them in the map frame.

Works on decoded messages as plain dicts (protobuf's JSON mapping with the schema's field
names, as ``google.protobuf.json_format.MessageToDict(..., preserving_proto_field_name=
True)`` gives them), so it reads what a viewer reads, not fleetlight's own objects.
:class:`SceneState` replays updates as a viewer does: entities replaced by id, deleted by
id, and dropped when their lifetime has passed.
"""

from __future__ import annotations

import base64
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import ListedColormap
from matplotlib.patches import Circle, FancyArrow, Rectangle

from fleetlight.viz.figures import new_figure

__all__ = ["SceneState", "draw_entities", "draw_grid", "write_scene"]


def _t(stamp: Mapping[str, Any] | None) -> float:
    """A protobuf Timestamp's JSON form (an RFC 3339 string) or dict, as seconds."""
    if stamp is None:
        return 0.0
    if isinstance(stamp, str):
        return float(np.datetime64(stamp.rstrip("Z"), "ns").astype(np.int64)) / 1e9
    return (
        float(stamp.get("seconds", stamp.get("sec", 0)))
        + float(stamp.get("nanos", stamp.get("nsec", 0))) / 1e9
    )


def _duration(d: Any) -> float:
    if d is None:
        return 0.0
    if isinstance(d, str):
        return float(d.rstrip("s"))
    return float(d.get("seconds", 0)) + float(d.get("nanos", 0)) / 1e9


class SceneState:
    """The entities a viewer shows after the updates so far (by id)."""

    def __init__(self) -> None:
        self.entities: dict[str, dict[str, Any]] = {}

    def apply(self, update: Mapping[str, Any]) -> None:
        for d in update.get("deletions", []):
            if d.get("type", "MATCHING_ID") == "ALL":
                self.entities.clear()
            else:
                self.entities.pop(d.get("id", ""), None)
        for e in update.get("entities", []):
            self.entities[e.get("id", "")] = dict(e)

    def at(self, t: float) -> list[dict[str, Any]]:
        """The entities visible at ``t`` seconds (lifetimes applied)."""
        out = []
        for e in self.entities.values():
            life = _duration(e.get("lifetime"))
            if life == 0 or _t(e.get("timestamp")) + life >= t:
                out.append(e)
        return out


def _xy(pose: Mapping[str, Any] | None) -> tuple[float, float]:
    p = (pose or {}).get("position", {})
    return float(p.get("x", 0.0)), float(p.get("y", 0.0))


def _yaw(pose: Mapping[str, Any] | None) -> float:
    q = (pose or {}).get("orientation", {})
    z, w = float(q.get("z", 0.0)), float(q.get("w", 1.0))
    return 2.0 * float(np.arctan2(z, w))


def _rgba(c: Mapping[str, Any] | None) -> tuple[float, float, float, float]:
    c = c or {}
    return (float(c.get("r", 0)), float(c.get("g", 0)), float(c.get("b", 0)), float(c.get("a", 0)))


def draw_grid(ax: Axes, grid: Mapping[str, Any]) -> None:
    """A one-byte-per-cell ``foxglove.Grid`` (the map): occupied cells black."""
    cols = int(grid["column_count"])
    raw = np.frombuffer(base64.b64decode(grid.get("data", "")), dtype=np.uint8)
    stride = int(grid.get("cell_stride", 1))
    cells = raw[:: max(stride, 1)].reshape(-1, cols)
    size = grid.get("cell_size", {})
    w, h = float(size.get("x", 1.0)), float(size.get("y", 1.0))
    x0, y0 = _xy(grid.get("pose"))
    ax.imshow(
        np.where(cells > 0, 1.0, np.nan),
        origin="lower",
        extent=(x0, x0 + cols * w, y0, y0 + cells.shape[0] * h),
        cmap=ListedColormap(["#8a9099"]),
        vmin=0,
        vmax=1,
        interpolation="nearest",
        zorder=1,
    )


def draw_entities(ax: Axes, entities: Sequence[Mapping[str, Any]], *, labels: bool = True) -> None:
    """Every primitive of ``entities`` seen from above: cubes as boxes, cylinders and
    spheres as discs, lines as polylines, arrows as arrows, texts as labels."""
    for e in entities:
        for c in e.get("cubes", []):
            x, y = _xy(c.get("pose"))
            s = c.get("size", {})
            w, h = float(s.get("x", 0)), float(s.get("y", 0))
            ax.add_patch(
                Rectangle((x - w / 2, y - h / 2), w, h, color=_rgba(c.get("color")), zorder=2, lw=0)
            )
        for ln in e.get("lines", []):
            pts = np.array([[p.get("x", 0.0), p.get("y", 0.0)] for p in ln.get("points", [])])
            if len(pts) < 2:
                continue
            if ln.get("type") == "LINE_LOOP":
                pts = np.vstack([pts, pts[:1]])
            rgba = _rgba(ln.get("color"))
            scaled = ln.get("scale_invariant", False)
            width = float(ln.get("thickness", 1.0)) if scaled else 1.2
            ax.plot(pts[:, 0], pts[:, 1], color=rgba, lw=min(width, 2.0), zorder=3,
                    ls="--" if ln.get("type") == "LINE_LOOP" else "-")  # fmt: skip
        for c in e.get("cylinders", []):
            x, y = _xy(c.get("pose"))
            r = float(c.get("size", {}).get("x", 0)) / 2
            ax.add_patch(Circle((x, y), r, color=_rgba(c.get("color")), zorder=4, lw=0))
        for sp in e.get("spheres", []):
            x, y = _xy(sp.get("pose"))
            r = float(sp.get("size", {}).get("x", 0)) / 2
            ax.add_patch(Circle((x, y), r, fc="none", ec=_rgba(sp.get("color")), lw=1.2, zorder=5))
        for a in e.get("arrows", []):
            x, y = _xy(a.get("pose"))
            yaw = _yaw(a.get("pose"))
            n = float(a.get("shaft_length", 0)) + float(a.get("head_length", 0))
            ax.add_patch(
                FancyArrow(x, y, n * np.cos(yaw) * 0.8, n * np.sin(yaw) * 0.8,
                           width=float(a.get("shaft_diameter", 0.1)),
                           head_width=float(a.get("head_diameter", 0.3)),
                           head_length=float(a.get("head_length", 0.2)) * 0.8,
                           length_includes_head=True, color=_rgba(a.get("color")), zorder=6, lw=0)
            )  # fmt: skip
        if labels:
            for t in e.get("texts", []):
                x, y = _xy(t.get("pose"))
                ax.text(x, y, t.get("text", ""), fontsize=4.5, color=_rgba(t.get("color"))[:3],
                        zorder=7, ha="left", va="bottom")  # fmt: skip


def write_scene(
    path: str | Path,
    entities: Sequence[Mapping[str, Any]],
    grid: Mapping[str, Any] | None,
    *,
    title: str = "",
    extent: tuple[float, float, float, float] | None = None,
    width: float = 10.0,
    dpi: int = 150,
) -> Path:
    """Draw ``entities`` (and the map ``grid``) into an image file; returns its path."""
    x0, x1, y0, y1 = extent if extent is not None else (0.0, 1.0, 0.0, 1.0)
    if extent is None and grid is not None:
        size = grid.get("cell_size", {})
        cols = int(grid["column_count"])
        rows = len(base64.b64decode(grid.get("data", ""))) // cols
        x1, y1 = cols * float(size.get("x", 1.0)), rows * float(size.get("y", 1.0))
    aspect = (y1 - y0) / max(x1 - x0, 1e-9)
    head = 0.35 if title else 0.0  # inches for the title
    fig = new_figure(width, width * aspect + head)
    fig.set_layout_engine("none")
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0 - head / (width * aspect + head)))
    ax.set_facecolor("#20242a")
    if grid is not None:
        draw_grid(ax, grid)
    draw_entities(ax, entities, labels=len(entities) < 120)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title, fontsize=9)
    out = Path(path)
    fig.savefig(out, dpi=dpi, facecolor="white")
    return out
