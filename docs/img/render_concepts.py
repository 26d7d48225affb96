"""Draw docs/img/concepts-zones.png: one coordinator update, the same four reports under
both policies, with what each stage found (conflicts, zones, stop areas, signals).

Nothing here is drawn by hand: the boxes, zones, signals and critical points are the
coordinator's own, read after ``Coordinator.update``. Run from the repository root:

    python docs/img/render_concepts.py docs/img/concepts-zones.png
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

import fleetlight as fl

RADIUS, SPEED = 1.5, 3.0
ROUTES = {  # robot id -> its planned path (a straight run, as a global planner might give)
    "a": [(6.0, 15.0), (47.0, 15.0)],  # eastbound: meets b, later d
    "b": [(14.0, 8.0), (14.0, 46.0)],  # northbound: at a's first crossing just before a
    "c": [(26.0, 11.0), (26.0, 46.0)],  # crosses a's path 5 s before a gets there: no conflict
    "d": [(38.0, 40.0), (38.0, 4.0)],  # southbound: at a's second crossing 2.4 s before a
}


def reports() -> list[fl.RobotReport]:
    out = []
    for rid, path in ROUTES.items():
        (x0, y0), (x1, y1) = path
        heading = math.atan2(y1 - y0, x1 - x0)
        out.append(
            fl.RobotReport(
                robot_id=rid, position=path[0], heading=heading, speed=SPEED,
                max_speed=SPEED, radius=RADIUS, path=path, stamp=0.0,
            )
        )  # fmt: skip
    return out


def box_patch(box: tuple[float, float, float, float], **kw: object) -> Rectangle:
    x0, y0, x1, y1 = box
    return Rectangle((x0, y0), x1 - x0, y1 - y0, **kw)  # type: ignore[arg-type]


def draw(ax: Axes, policy: str) -> None:
    coord = fl.Coordinator(fl.CoordinatorConfig(policy=policy))
    signals = coord.update(reports(), now=0.0)
    for i, zone in enumerate(coord.zones):
        ax.add_patch(box_patch(zone.stop_area, fill=False, ls="--", lw=1.2, ec="0.35"))
        ax.add_patch(box_patch(zone.box, fc="gold", alpha=0.35, ec="darkgoldenrod", lw=1.5))
        above = i % 2 == 0  # labels of neighbouring zones above and below, apart
        ax.annotate(
            f"zone {zone.zone_id}: {', '.join(sorted(zone.robot_ids))}",
            (zone.stop_area[0], zone.stop_area[3] if above else zone.stop_area[1]),
            xytext=(2, 3 if above else -3), textcoords="offset points",
            va="bottom" if above else "top", fontsize=8, color="0.25",
        )  # fmt: skip
    for conflict in coord.conflicts:
        ax.add_patch(box_patch(conflict.box, fill=False, hatch="////", ec="tab:orange", lw=0))
    for rid, path in ROUTES.items():
        xs, ys = zip(*path, strict=True)
        ax.plot(xs, ys, ls=":", lw=1.5, color="0.4")
        ax.plot(*path[-1], marker="*", ms=10, color="0.4")
        go = signals[rid] is fl.Signal.GO
        ax.add_patch(Circle(path[0], RADIUS, fc="tab:green" if go else "tab:red", ec="k"))
        ax.annotate(rid, path[0], ha="center", va="center", color="w", weight="bold")
    for point in signals.critical_points.values():
        ax.plot(*point, marker="x", ms=9, mew=2.5, color="tab:red")
    ax.set_title(
        f"policy={policy!r}: {len(coord.zones)} zone(s), "
        f"STOP: {', '.join(sorted(r for r in ROUTES if signals[r] is fl.Signal.STOP))}",
        fontsize=10,
    )
    ax.set_xlim(0, 50)
    ax.set_ylim(2, 48)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def main(out: Path) -> None:
    fig = Figure(figsize=(10, 5.4), dpi=100)  # no pyplot: no backend, no global state
    axes = fig.subplots(1, 2)
    for ax, policy in zip(axes, ("paper", "precedence"), strict=True):
        draw(ax, policy)
    fig.text(
        0.5, 0.02,
        "dotted: planned paths (stars: goals); hatched: pairwise conflicts; yellow: zones; "
        "dashed: stop areas;\ngreen/red: GO/STOP; x: a follower's critical point "
        "(where it must stop if its leader is still in the way)",
        ha="center", fontsize=8.5,
    )  # fmt: skip
    fig.subplots_adjust(left=0.02, right=0.98, top=0.93, bottom=0.13, wspace=0.05)
    fig.savefig(out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "docs/img/concepts-zones.png"))
