"""Benchmark: simulation cost at fleet scale on the warehouse (issue: beyond 10 robots).

1. Per robot-step cost at 10 and 200 robots on the same map (the built-in
   ``warehouse-10-20-10-2-1`` at cell size 6: 966 x 378 cells), lifelong, after a warm-up:
   wall seconds of ``--sample-steps`` steps / (robots x steps), for decentralized and for
   hybrid with each of ``--policies``; the 200 / 10 ratio against the target (<= 1.5), and
   the share per phase (``Simulation(timing=True)``). ``--repeats`` samples per point, the
   median taken (the upper one of an even count).
2. Global planning on the large map: A* between random free cells (median and max ms).
3. The wall time of one 200-robot lifelong run of ``--steps`` steps (6,000 = 10 simulated
   minutes at dt 0.1 s) in each of ``--long-modes`` (hybrid: the first policy), against the
   target (<= 300 s), set-up included.

    python bench/bench_scale.py [--steps 6000] [--sample-steps 100] [--repeats 3]
                                [--policies paper,precedence]
                                [--long-modes decentralized,hybrid] [--seed 1]

numba kernels are compiled (or loaded from cache) before timing. One process, one thread.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from fleetlight.nav import plan_path
from fleetlight.sim import SimConfig, Simulation, World
from fleetlight.sim.lifelong import RandomTasks, lifelong_result, lifelong_scenario
from fleetlight.sim.maps import builtin_map, load_map
from fleetlight.sim.simulation import PHASES

PER_STEP_RATIO_TARGET = 1.5
LONG_RUN_TARGET_S = 300.0


def simulation(
    world: World, n: int, seed: int, mode: str, policy: str | None, steps: int
) -> Simulation:
    cfg = SimConfig()
    tasks = RandomTasks.for_seed(world, cfg.planner.inflation_cells, seed)
    sc = lifelong_scenario(n, seed, tasks, world=world, config=cfg)
    return Simulation(
        sc, mode, tasks=tasks, duration=steps * cfg.dt, timing=True,
        policy=policy if mode == "hybrid" else None,
    )  # fmt: skip


def per_robot_step(
    world: World, n: int, seed: int, mode: str, policy: str | None, warmup: int, steps: int
) -> tuple[float, dict[str, float]]:
    """Microseconds per robot-step over ``steps`` steps after ``warmup``, and phase shares."""
    sim = simulation(world, n, seed, mode, policy, warmup + steps)
    for _ in range(warmup):
        sim.step()
    before = dict(sim.phase_times)
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.step()
    wall = time.perf_counter() - t0
    phases = {k: sim.phase_times[k] - before[k] for k in PHASES}
    return wall / (n * steps) * 1e6, {k: v / wall for k, v in phases.items()}


def astar_times(world: World, queries: int, seed: int) -> list[float]:
    blocked = world.inflated(SimConfig().planner.inflation_cells)
    free = world.free_cells(SimConfig().planner.inflation_cells).astype(np.float64) + 0.5
    rng = np.random.default_rng(seed)
    plan_path(blocked, tuple(free[0]), tuple(free[1]))  # compile / load
    out = []
    for _ in range(queries):
        s, g = free[rng.integers(len(free), size=2)]
        t0 = time.perf_counter()
        plan_path(blocked, (float(s[0]), float(s[1])), (float(g[0]), float(g[1])))
        out.append(time.perf_counter() - t0)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=6000, help="Steps of the 200-robot long run.")
    ap.add_argument("--sample-steps", type=int, default=100, help="Timed steps per cost sample.")
    ap.add_argument("--warmup", type=int, default=20)
    ap.add_argument("--policies", default="precedence,paper")
    ap.add_argument("--repeats", type=int, default=3, help="Samples per point (median).")
    ap.add_argument("--long-modes", default="decentralized,hybrid")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--sizes", default="10,200")
    args = ap.parse_args()
    small, large = (int(s) for s in args.sizes.split(","))
    world = load_map(builtin_map("warehouse-10-20-10-2-1"), cell_size=6)
    print(f"map {world.name} x6: {world.width} x {world.height} cells, {len(world.boxes)} boxes")
    policies = [p.strip() for p in args.policies.split(",") if p.strip()]
    # compile / load the kernels outside the timings
    per_robot_step(world, 2, args.seed, "hybrid", policies[0], 2, 2)

    print(
        f"\n1. per robot-step cost, {args.sample_steps} steps after {args.warmup}, lifelong,"
        f" median of {args.repeats}"
    )
    systems = [("decentralized", None)] + [("hybrid", p) for p in policies]
    for mode, policy in systems:
        label = mode if policy is None else f"hybrid-{policy}"
        # the two sizes alternate, so that a change in machine load hits both alike
        samples: dict[int, list[tuple[float, dict[str, float]]]] = {small: [], large: []}
        for _ in range(args.repeats):
            for n in (small, large):
                samples[n].append(
                    per_robot_step(
                        world, n, args.seed, mode, policy, args.warmup, args.sample_steps
                    )
                )
        costs = {}
        for n in (small, large):
            spread = ", ".join(f"{s[0]:.1f}" for s in samples[n])
            us, share = sorted(samples[n], key=lambda s: s[0])[len(samples[n]) // 2]
            costs[n] = us
            top = ", ".join(f"{k} {100 * v:.0f}%" for k, v in share.items() if v >= 0.01)
            print(f"  {label:24s} {n:4d} robots: {us:8.1f} us/robot-step  [{spread}]  ({top})")
        ratio = costs[large] / costs[small]
        verdict = "PASS" if ratio <= PER_STEP_RATIO_TARGET else "FAIL"
        print(
            f"  {label:24s} ratio {large}/{small}: {ratio:.2f}"
            f" (target <= {PER_STEP_RATIO_TARGET}) {verdict}"
        )

    times = astar_times(world, 30, args.seed)
    print(
        f"\n2. A* on {world.width} x {world.height}, 30 random free-cell pairs:"
        f" median {1e3 * statistics.median(times):.1f} ms, max {1e3 * max(times):.1f} ms"
    )

    for long_mode in [m.strip() for m in args.long_modes.split(",") if m.strip()]:
        policy = policies[0] if long_mode == "hybrid" else None
        label = long_mode if policy is None else f"hybrid-{policy}"
        print(f"\n3. {large}-robot lifelong run, {args.steps} steps ({label})")
        t0 = time.perf_counter()
        sim = simulation(world, large, args.seed, long_mode, policy, args.steps)
        setup = time.perf_counter() - t0
        sim.run()
        wall = time.perf_counter() - t0
        s = lifelong_result(sim).summary()
        verdict = "PASS" if wall <= LONG_RUN_TARGET_S * args.steps / 6000 else "FAIL"
        print(
            f"  wall {wall:.1f} s (set-up {setup:.1f} s), target <= {LONG_RUN_TARGET_S:.0f} s"
            f" for 6,000 steps, scaled to {args.steps}: {verdict}"
        )
        print(
            f"  tasks completed {s['tasks_completed']} ({s['throughput_per_hour']:.0f} per hour),"
            f" contacts {s['robot_collisions']} robot-robot / {s['obstacle_collisions']}"
            f" robot-obstacle, replans {s['replans']}, deadlocks {s['deadlocks']}"
        )


if __name__ == "__main__":
    main()
