"""Where the cross-dock's held robots stand: `held.png` of flow.md.

Runs trial 0 of the 200-robot cross-dock (seed 1985590996, precedence with guidance, as
`fleetlight run` does) with the default guidance and with `crossing.toml`, samples every
robot every 2 s from 150 s to 400 s, and draws the mean number of held robots per map
cell. About 4 minutes a run on the 2-core machine.

    python docs/results/flow/crossdock-200-crossing/held.py
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from fleetlight.configfile import RunConfig, load_config
from fleetlight.sim import Mode
from fleetlight.sim.maps import builtin_map
from fleetlight.sim.workload import Workload

HERE = Path(__file__).parent
SEED, ROBOTS, CELL, START, END = 1985590996, 200, 4, 150.0, 400.0


def sample(config: RunConfig) -> tuple[np.ndarray, np.ndarray, int]:
    """Held robots and all robots per map cell, summed over the samples; the sample count."""
    work = Workload(map="crossdock", cell_size=CELL, lifelong=True, duration=END)
    ready = work.prepare(config.sim)
    tasks = ready.task_source(work, SEED)
    scenario = ready.scenario(work, ROBOTS, SEED, tasks)
    coordinator = dataclasses.replace(config.coordinator, policy="precedence")  # as --policy
    sim = ready.simulation(
        work, scenario, tasks, Mode.HYBRID, coordinator=coordinator, guidance=config.guidance
    )
    shape = (ready.world.height // CELL, ready.world.width // CELL)
    held, every, samples = np.zeros(shape), np.zeros(shape), 0
    while not sim.done:
        sim.step()
        if sim.step_count % 20 or sim.t < START:
            continue
        samples += 1
        for r in sim.robots:
            cell = (int(r.y // CELL), int(r.x // CELL))
            every[cell] += 1
            held[cell] += r.held
    return held, every, samples


def main() -> None:
    text = builtin_map("crossdock").read_text().splitlines()
    rows = text[text.index("map") + 1 :]
    walls = np.array([[c == "@" for c in row] for row in rows[::-1]])
    runs = [
        ("default guidance", RunConfig()),
        ("cross = 8, path_deviation = 0.25", load_config(HERE / "crossing.toml")),
    ]
    fig, axes = plt.subplots(len(runs), 1, figsize=(10, 2.6 * len(runs)), squeeze=False)
    for ax, (title, config) in zip(axes[:, 0], runs, strict=True):
        held, every, n = sample(config)
        h, a = held / n, every / n
        print(f"{title}: {h.sum():.1f} of {a.sum():.0f} robots held on average")
        im = ax.imshow(np.ma.masked_where(walls, h), origin="lower", cmap="magma_r", vmin=0,
                       vmax=0.6, interpolation="nearest")  # fmt: skip
        ax.imshow(np.ma.masked_where(~walls, walls), origin="lower", cmap="Greys", vmin=0,
                  vmax=1.5, interpolation="nearest")  # fmt: skip
        ax.set_title(f"{title}: {h.sum():.0f} of {a.sum():.0f} robots held (mean, t = "
                     f"{START:.0f}-{END:.0f} s)", fontsize=9)  # fmt: skip
        ax.set_xticks([])
        ax.set_yticks([])
    fig.colorbar(im, ax=axes[:, 0].tolist(), shrink=0.8, label="held robots per map cell (mean)")
    fig.savefig(HERE / "held.png", dpi=110, bbox_inches="tight")


if __name__ == "__main__":
    main()
