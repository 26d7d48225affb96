"""What a sweep runs: robot counts x trials x modes, and every trial's seed (paper, Sec. 4).

The design is paired: trial ``i`` with ``n`` robots uses the same seed, hence the same
starts, goals and patience, in every mode. Seeds are derived from ``(base_seed, n, i)`` with
numpy's seed hashing::

    seed = SeedSequence(entropy=base_seed, spawn_key=(n, i)).generate_state(1)[0]

a 32-bit integer. ``spawn_key`` is numpy's documented way to derive independent child streams,
so trials do not share random streams however the counts and indices line up, and extending a
sweep (more trials, more robot counts) leaves the seeds of the trials already run unchanged.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from fleetlight.sim.results import Mode

__all__ = [
    "SEED_RULE",
    "SweepPlan",
    "TrialSpec",
    "parse_modes",
    "parse_robot_counts",
    "trial_seed",
]

SEED_RULE = (
    "numpy.random.SeedSequence(entropy=base_seed, spawn_key=(n_robots, trial)).generate_state(1)[0]"
)
"""The seed derivation, as recorded in every manifest."""

MAX_ROBOTS = 1000
"""Upper bound on a robot count from the command line (a typo guard, not a model limit)."""


def trial_seed(base_seed: int, n_robots: int, trial: int) -> int:
    """The seed of trial ``trial`` (0-based) with ``n_robots`` robots; same in every mode.

    >>> trial_seed(0, 8, 17) == trial_seed(0, 8, 17)
    True
    >>> trial_seed(0, 8, 17) != trial_seed(0, 8, 18) != trial_seed(1, 8, 17)
    True
    """
    if base_seed < 0 or n_robots < 1 or trial < 0:
        raise ValueError(
            f"need base_seed >= 0, n_robots >= 1, trial >= 0; got {base_seed}, {n_robots}, {trial}"
        )
    seq = np.random.SeedSequence(entropy=base_seed, spawn_key=(n_robots, trial))
    return int(seq.generate_state(1, dtype=np.uint32)[0])


@dataclass(frozen=True, slots=True, kw_only=True)
class TrialSpec:
    """One simulation to run: robot count, trial index, mode and its derived seed."""

    n_robots: int
    trial: int
    mode: Mode
    seed: int

    @property
    def key(self) -> str:
        """File-name-safe unique key, e.g. ``hybrid-n08-t0017``."""
        return f"{self.mode.value}-n{self.n_robots:02d}-t{self.trial:04d}"


@dataclass(frozen=True, slots=True, kw_only=True)
class SweepPlan:
    """A full factorial sweep: every robot count x every trial index x every mode."""

    robot_counts: tuple[int, ...]
    trials: int
    """Trials per robot count and mode."""
    modes: tuple[Mode, ...] = (Mode.HYBRID, Mode.DECENTRALIZED)
    base_seed: int = 0

    def __post_init__(self) -> None:
        if not self.robot_counts or any(n < 1 for n in self.robot_counts):
            raise ValueError(f"robot counts must be >= 1, got {list(self.robot_counts)}")
        if self.trials < 1:
            raise ValueError(f"trials must be >= 1, got {self.trials}")
        if not self.modes:
            raise ValueError("at least one mode is needed")
        if self.base_seed < 0:
            raise ValueError(f"the base seed must be >= 0, got {self.base_seed}")

    def specs(self) -> list[TrialSpec]:
        """Every trial of the sweep, largest robot counts first.

        Big trials first so that the slowest work starts early and the pool does not end on
        a long tail (longest-processing-time-first); a trial's modes are adjacent.
        """
        return [
            TrialSpec(n_robots=n, trial=i, mode=m, seed=trial_seed(self.base_seed, n, i))
            for n in sorted(set(self.robot_counts), reverse=True)
            for i in range(self.trials)
            for m in self.modes
        ]

    def to_dict(self) -> dict[str, object]:
        return {
            "robot_counts": sorted(set(self.robot_counts)),
            "trials": self.trials,
            "modes": [m.value for m in self.modes],
            "base_seed": self.base_seed,
        }


_RANGE = re.compile(r"^\s*(-?\d+)\s*(?:-\s*(-?\d+)\s*)?$")


def parse_robot_counts(text: str) -> tuple[int, ...]:
    """Parse ``"5"``, ``"1-10"`` or ``"1,2,5-7"`` into sorted distinct counts; ValueError if bad.

    >>> parse_robot_counts("1-3,8")
    (1, 2, 3, 8)
    """
    counts: set[int] = set()
    for part in text.split(","):
        m = _RANGE.match(part)
        if m is None:
            raise ValueError(
                f"invalid robot count {part.strip()!r}: use N, A-B or a comma list like 1-5,8"
            )
        lo = int(m.group(1))
        hi = int(m.group(2)) if m.group(2) is not None else lo
        if lo > hi:
            raise ValueError(
                f"empty robot range {lo}-{hi}: the first count must not exceed the last"
            )
        if lo < 1:
            raise ValueError(f"robot counts must be >= 1, got {lo}")
        if hi > MAX_ROBOTS:
            raise ValueError(f"robot counts must be <= {MAX_ROBOTS}, got {hi}")
        counts.update(range(lo, hi + 1))
    return tuple(sorted(counts))


def parse_modes(text: str) -> tuple[Mode, ...]:
    """Parse ``"hybrid,decentralized"`` into distinct modes, in order; ValueError if bad."""
    modes: list[Mode] = []
    for part in text.split(","):
        name = part.strip()
        if not name:
            raise ValueError(f"empty mode in {text!r}")
        mode = Mode.parse(name)
        if mode not in modes:
            modes.append(mode)
    return tuple(modes)
