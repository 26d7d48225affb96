"""Benchmark: the traffic field and priced A* on the warehouse (issue 25).

Fleet: ``--robots`` robots at random free cells of the MovingAI warehouse at cell size 6
(966 x 378 cells), each with an A* path to a random free goal (the simulator's first
plans). Timed with ``time.perf_counter`` (process CPU time beside it, as a check on a busy
machine):

* ``set_path``: counting one robot's new plan in the field (what a replan costs);
* ``update``: one fleet report at 10 Hz in steady state (every robot reports; only plans
  older than ``refresh`` are recounted, as in the simulator and the ROS 2 transport);
* ``cost``: the cost array one planner asks for (without its own plan);
* ``A*``: a plan with the field's costs against a plain plan, same start and goal.

    python bench/bench_guidance.py --robots 200
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from fleetlight.core.guidance import GuidanceConfig, TrafficField
from fleetlight.nav.astar import MoveCosts, plan_path
from fleetlight.sim.maps import builtin_map, load_map


def _timed(fn, repeat: int) -> tuple[float, float, float, float]:  # type: ignore[no-untyped-def]
    """Median wall, median cpu, mean wall, max wall (s) of ``repeat`` calls."""
    wall, cpu = [], []
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - w0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall), statistics.median(cpu), statistics.mean(wall), max(wall)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--plans", type=int, default=20, help="A* plans timed each way")
    args = ap.parse_args()
    world = load_map(builtin_map("warehouse-10-20-10-2-1"), cell_size=6)
    blocked = world.inflated(2)
    free = np.argwhere(~blocked)
    rng = np.random.default_rng(args.seed)
    cfg = GuidanceConfig()
    field = TrafficField(cfg, width=world.width, height=world.height)
    speed = 3.0

    def pick() -> tuple[float, float]:
        r, c = free[int(rng.integers(len(free)))]
        return (float(c) + 0.5, float(r) + 0.5)

    starts = [pick() for _ in range(args.robots)]
    paths = []
    for s in starts:
        p = plan_path(blocked, s, pick())
        paths.append(p if p is not None else np.array([s, s]))
    t0 = time.perf_counter()
    for i, p in enumerate(paths):
        field.set_path(f"r{i:03d}", p, now=0.0, speed=speed, version=1)
    count_all = time.perf_counter() - t0
    ids = [f"r{i:03d}" for i in range(args.robots)]
    pos = np.array(starts)
    speeds = np.full(args.robots, speed)
    versions = [1] * args.robots
    ticks = iter(np.arange(1, 1000) * 0.1)

    def one_update() -> None:
        field.update(ids, pos, paths, now=float(next(ticks)), speeds=speeds, versions=versions)

    upd = _timed(one_update, 100)
    cost = _timed(lambda: field.cost(exclude="r000"), 20)
    one = _timed(lambda: field.set_path("r000", paths[0], now=0.0, speed=speed), 50)
    plain_t, guided_t, longer = [], [], []
    for _ in range(args.plans):
        s, g = pick(), pick()
        w0 = time.perf_counter()
        a = plan_path(blocked, s, g)
        w1 = time.perf_counter()
        costs = MoveCosts(cell=cfg.cell, dynamic=field.cost(), window_length=cfg.window * speed)
        w2 = time.perf_counter()
        b = plan_path(blocked, s, g, costs)
        w3 = time.perf_counter()
        plain_t.append(w1 - w0)
        guided_t.append(w3 - w2)
        if a is not None and b is not None and len(a) > 1:
            longer.append(len(b) / len(a))
    print(f"warehouse x6 ({world.width} x {world.height} cells), {args.robots} robots, field"
          f" {field.rows} x {field.cols} cells of {cfg.cell}, {cfg.windows} windows of"
          f" {cfg.window:g} s")  # fmt: skip
    print(f"  count every first plan: {count_all * 1e3:.1f} ms"
          f" ({count_all / args.robots * 1e6:.0f} us per robot)")  # fmt: skip
    print(f"  set_path (one replan):  {one[0] * 1e6:.0f} us wall, {one[1] * 1e6:.0f} us cpu")
    print(
        f"  update (10 Hz report):  {upd[0] * 1e3:.2f} ms wall median ({upd[1] * 1e3:.2f} ms"
        f" cpu), mean {upd[2] * 1e3:.2f} ms, max {upd[3] * 1e3:.1f} ms (every plan counted at"
        f" t = 0 falls due together {cfg.refresh:g} s later)"
    )
    print(f"  cost (one planner):     {cost[0] * 1e3:.2f} ms wall, {cost[1] * 1e3:.2f} ms cpu")
    print(
        f"  A* plain / priced:      {statistics.median(plain_t) * 1e3:.1f} /"
        f" {statistics.median(guided_t) * 1e3:.1f} ms median over {args.plans} plans;"
        f" priced paths {statistics.median(longer):.3f}x the cells of plain ones (median)"
    )


if __name__ == "__main__":
    main()
