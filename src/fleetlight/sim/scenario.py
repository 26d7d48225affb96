"""Trial scenarios: every robot's start pose, goal and patience, drawn from a seed (paper Sec. 4).

The paper assigns "random start and goal positions, with the goal constrained to be at least
75% of the map's width away from the start", and a per-robot patience "from being stuck for 3 to
6 seconds" before a replan. ``Scenario.paper`` draws exactly that, as a pure function of
``(n_robots, seed, config, world)``.

Randomness: ``np.random.SeedSequence(seed).spawn(3)`` gives three independent streams, used for
(0) start and goal positions, (1) start headings, (2) patience. Keeping them apart means that
overriding the starts or goals leaves the patience draw unchanged. The step loop should take its
own randomness from other children (e.g. ``SeedSequence(seed).spawn(4)[3]``) or from
``default_rng(seed)``, which is independent of all three.
"""

from __future__ import annotations

import dataclasses
import math
import operator
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from fleetlight.core._typing import FloatArray, readonly
from fleetlight.sim.config import SimConfig
from fleetlight.sim.world import World

__all__ = ["Scenario"]


_DICT_KEYS = frozenset({"seed", "world", "n_robots", "starts", "goals", "patience"})


def _robot_count(n_robots: int) -> int:
    if isinstance(n_robots, bool):
        raise ValueError(f"n_robots must be an integer >= 1, got {n_robots!r}")
    try:
        n = operator.index(n_robots)
    except TypeError:
        raise ValueError(f"n_robots must be an integer >= 1, got {n_robots!r}") from None
    if n < 1:
        raise ValueError(f"n_robots must be >= 1, got {n}")
    return n


def _check_seed(seed: int | None, *, allow_none: bool) -> int | None:
    if seed is None and allow_none:
        return None
    if isinstance(seed, bool):
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    try:
        s = operator.index(seed)  # type: ignore[arg-type]
    except TypeError:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}") from None
    if s < 0:
        raise ValueError(f"seed must be a non-negative integer, got {s}")
    return s


def _points(what: str, value: npt.ArrayLike, dim: int, n: int | None) -> FloatArray:
    """``value`` as a fresh ``(n, dim)`` float64 array of finite numbers, or ValueError."""
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be {dim} numbers per robot, got {value!r}") from None
    if a.ndim != 2 or a.shape[1] != dim:
        if a.ndim == 2 and a.shape[0] == 0:
            raise ValueError(f"{what}: a scenario needs at least one robot")
        names = "(x, y, theta)" if dim == 3 else "(x, y)"
        raise ValueError(f"{what} must be a sequence of {names}, got shape {a.shape}")
    if n is not None and a.shape[0] != n:
        raise ValueError(f"{what} has {a.shape[0]} entries for {n} robots")
    bad = np.flatnonzero(~np.isfinite(a).all(axis=1))
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"{what}[{i}] must be finite, got {a[i].tolist()}")
    return a


def _check_inside(world: World, what: str, xy: FloatArray) -> None:
    # Half-open like the cells: [0, width) x [0, height).
    x, y = xy[:, 0], xy[:, 1]
    out = np.flatnonzero(~((x >= 0) & (x < world.width) & (y >= 0) & (y < world.height)))
    if out.size:
        i = int(out[0])
        raise ValueError(
            f"{what}[{i}] = ({x[i]}, {y[i]}) lies outside the {world.width} x {world.height}"
            f" map {world.name!r}"
        )


_BATCH = 256
"""(start, goal) pairs drawn and tested per vectorised rejection round; fixed, for determinism."""
"""Whole draws tried before ``Scenario.paper`` gives up (a candidate for ``ScenarioParams``)."""


class _Stuck(Exception):
    """No valid (start, goal) pair found for ``robot`` within the per-robot draw budget."""

    def __init__(self, robot: int, after_random_draws: bool) -> None:
        super().__init__(robot)
        self.robot = robot
        self.after_random_draws = after_random_draws


def _draw_once(
    cand: FloatArray,
    sep2: float,
    pair2: float,
    budget: int,
    n: int,
    fixed_starts: FloatArray | None,
    fixed_goals: FloatArray | None,
    rng: np.random.Generator,
) -> tuple[FloatArray, FloatArray]:
    """One sequential draw of every robot's (start, goal) pair, or ``_Stuck``."""
    m = cand.shape[0]

    def far(p: FloatArray) -> npt.NDArray[np.bool_]:
        d = cand - p
        result: npt.NDArray[np.bool_] = d[:, 0] ** 2 + d[:, 1] ** 2 >= sep2
        return result

    free = np.ones(m, dtype=np.bool_)  # candidates clear of every point placed so far
    for fixed in (fixed_starts, fixed_goals):
        if fixed is not None:
            for p in fixed:
                free &= far(p)
    starts = np.empty((n, 2)) if fixed_starts is None else fixed_starts.copy()
    goals = np.empty((n, 2)) if fixed_goals is None else fixed_goals.copy()
    ones = np.ones(_BATCH, dtype=np.bool_)
    for i in range(n):
        left = budget
        while True:
            if left <= 0 or not free.any():
                raise _Stuck(i, after_random_draws=i > 0)
            k = min(_BATCH, left)
            left -= k
            if fixed_starts is None:
                s_idx = rng.integers(m, size=k)
                s_xy, s_ok = cand[s_idx], free[s_idx]
            else:
                s_xy, s_ok = np.broadcast_to(starts[i], (k, 2)), ones[:k]
            if fixed_goals is None:
                g_idx = rng.integers(m, size=k)
                g_xy, g_ok = cand[g_idx], free[g_idx]
            else:
                g_xy, g_ok = np.broadcast_to(goals[i], (k, 2)), ones[:k]
            d = s_xy - g_xy
            ok = s_ok & g_ok & (d[:, 0] ** 2 + d[:, 1] ** 2 >= pair2)
            if ok.any():
                j = int(np.argmax(ok))  # the first valid pair, as if drawn one at a time
                break
        if fixed_starts is None:
            starts[i] = s_xy[j]
            free &= far(starts[i])
        if fixed_goals is None:
            goals[i] = g_xy[j]
            free &= far(goals[i])
    return starts, goals


def _draw_positions(
    world: World,
    config: SimConfig,
    n: int,
    fixed_starts: FloatArray | None,
    fixed_goals: FloatArray | None,
    rng: np.random.Generator,
) -> tuple[FloatArray, FloatArray]:
    """Starts and goals ``(n, 2)`` on free cell centres under the paper's constraints.

    Rejection sampling, robot by robot: a (start, goal) pair of candidate cell centres is drawn
    uniformly and kept if both points keep ``min_separation`` from every point placed so far
    and from each other, and the goal lies ``min_goal_distance`` from the start; so the kept
    pair is uniform among the valid ones. Pairs are drawn and tested ``_BATCH`` at a time (the
    first valid one wins), which changes only speed. A robot gets ``max_draw_attempts`` pair
    draws; when earlier robots leave it none that fit, the whole draw is rejected and repeated,
    ``config.scenario.max_redraws`` times at most. Explicit points are placed first and
    constrain the drawn ones; an explicit start or goal stays fixed in its robot's pair.
    """
    sc = config.scenario
    if sc.max_draw_attempts < 1:
        raise ValueError(f"max_draw_attempts must be >= 1, got {sc.max_draw_attempts}")
    inflation = config.planner.inflation_cells
    cand = world.free_cells(inflation).astype(np.float64) + 0.5
    sep2 = (sc.min_separation_diameters * config.robot.diameter) ** 2
    goal2 = (sc.min_goal_distance_fraction * world.width) ** 2
    draws = 0
    while True:
        draws += 1
        try:
            return _draw_once(
                cand,
                sep2,
                max(sep2, goal2),
                sc.max_draw_attempts,
                n,
                fixed_starts,
                fixed_goals,
                rng,
            )
        except _Stuck as stuck:
            # Stuck at the first drawn robot: only explicit points came before, so a redraw
            # would face the same odds again.
            if draws >= config.scenario.max_redraws or not stuck.after_random_draws:
                raise ValueError(
                    f"cannot place {n} robots on map {world.name!r}: no valid start and goal"
                    f" for robot {stuck.robot} within {sc.max_draw_attempts} draw attempts"
                    f" ({draws} whole draws tried); constraints: starts and goals"
                    f" {math.sqrt(sep2):g} apart, each goal {math.sqrt(goal2):g} from its start,"
                    f" on cells free after {inflation}-cell inflation"
                ) from None


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Scenario:
    """One trial's robots: start poses, goals and patience on a world, under a config.

    Arrays are float64, read-only, validated on construction (also by ``dataclasses.replace``):
    ``starts`` ``(n, 3)`` x, y (cells), theta (radians CCW from +x); ``goals`` ``(n, 2)`` cells;
    ``patience`` ``(n,)`` seconds of being stuck before a replan. ``seed`` is None for a
    hand-built scenario.

    >>> sc = Scenario.paper(3, seed=7)
    >>> sc.n_robots, sc.starts.shape, sc.goals.shape, sc.patience.shape
    (3, (3, 3), (3, 2), (3,))
    >>> sc == Scenario.paper(3, seed=7)
    True
    """

    world: World
    config: SimConfig
    seed: int | None
    starts: FloatArray
    goals: FloatArray
    patience: FloatArray

    def __post_init__(self) -> None:
        if not isinstance(self.world, World):
            raise TypeError(f"world must be a World, got {type(self.world).__name__}")
        if not isinstance(self.config, SimConfig):
            raise TypeError(f"config must be a SimConfig, got {type(self.config).__name__}")
        seed = _check_seed(self.seed, allow_none=True)
        starts = _points("starts", self.starts, 3, None)
        n = starts.shape[0]
        if n < 1:
            raise ValueError("a scenario needs at least one robot")
        goals = _points("goals", self.goals, 2, n)
        patience = np.array(self.patience, dtype=np.float64)
        if patience.shape != (n,):
            raise ValueError(f"patience must have shape ({n},), got {patience.shape}")
        if not bool(np.all(np.isfinite(patience) & (patience >= 0))):
            raise ValueError(f"patience must be finite and >= 0 seconds, got {patience.tolist()}")
        _check_inside(self.world, "starts", starts[:, :2])
        _check_inside(self.world, "goals", goals)
        object.__setattr__(self, "seed", seed)
        object.__setattr__(self, "starts", readonly(starts))
        object.__setattr__(self, "goals", readonly(goals))
        object.__setattr__(self, "patience", readonly(patience))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Scenario):
            return NotImplemented
        return (
            self.seed == other.seed
            and self.config == other.config
            and self.world == other.world
            and bool(np.array_equal(self.starts, other.starts))
            and bool(np.array_equal(self.goals, other.goals))
            and bool(np.array_equal(self.patience, other.patience))
        )

    def __hash__(self) -> int:
        return hash(
            (
                self.world,
                self.config,
                self.seed,
                self.starts.tobytes(),
                self.goals.tobytes(),
                self.patience.tobytes(),
            )
        )

    def __reduce__(self) -> tuple[object, ...]:
        # Rebuild on unpickling so the arrays come back validated and read-only.
        return (
            _scenario_from_state,
            (self.world, self.config, self.seed, self.starts, self.goals, self.patience),
        )

    def __repr__(self) -> str:
        return f"Scenario(world={self.world.name!r}, n_robots={self.n_robots}, seed={self.seed})"

    @property
    def n_robots(self) -> int:
        """Number of robots."""
        return int(self.starts.shape[0])

    @classmethod
    def paper(
        cls,
        n_robots: int,
        seed: int,
        *,
        config: SimConfig = SimConfig(),
        world: World | None = None,
        starts: npt.ArrayLike | None = None,
        goals: npt.ArrayLike | None = None,
    ) -> Scenario:
        """Draw the paper's random scenario for ``n_robots`` robots from ``seed``.

        Starts and goals lie on centres of cells free after inflating obstacles by
        ``config.planner.inflation_cells``; all of them keep at least
        ``min_separation_diameters * diameter`` from each other (a robot's own start and goal
        too); each goal lies at least ``min_goal_distance_fraction * world.width`` from its
        start; headings are uniform in [-pi, pi); patience is uniform in
        [``config.patience_min``, ``config.patience_max``] seconds. ``world`` defaults to
        ``World.paper(config.world)``.

        Explicit ``starts`` ``[(x, y, theta), ...]`` and/or ``goals`` ``[(x, y), ...]`` replace
        the draw; they must lie in the map but need not meet the draw's constraints (drawn
        points still keep clear of them). Raises ValueError on bad input or when the
        constraints cannot be met: ``config.scenario.max_draw_attempts`` (start, goal) pair
        draws per robot, ``config.scenario.max_redraws`` whole draws. Rejection sampling,
        vectorised: about 1 ms for 10 robots on the paper world.

        >>> sc = Scenario.paper(2, seed=0, goals=[(10.5, 45.5), (45.5, 10.5)])
        >>> sc.goals.tolist()
        [[10.5, 45.5], [45.5, 10.5]]
        """
        n = _robot_count(n_robots)
        s = _check_seed(seed, allow_none=False)
        if not config.patience_min <= config.patience_max:
            raise ValueError(
                f"patience_min ({config.patience_min}) must not exceed"
                f" patience_max ({config.patience_max})"
            )
        w = World.paper(config.world) if world is None else world
        fixed_starts = None if starts is None else _points("starts", starts, 3, n)
        fixed_goals = None if goals is None else _points("goals", goals, 2, n)
        if fixed_starts is not None:
            _check_inside(w, "starts", fixed_starts[:, :2])
        if fixed_goals is not None:
            _check_inside(w, "goals", fixed_goals)

        position_seq, heading_seq, patience_seq = np.random.SeedSequence(s).spawn(3)
        if fixed_starts is not None and fixed_goals is not None:
            start_xy, goal_xy = fixed_starts[:, :2], fixed_goals
        else:
            start_xy, goal_xy = _draw_positions(
                w,
                config,
                n,
                None if fixed_starts is None else fixed_starts[:, :2],
                fixed_goals,
                np.random.default_rng(position_seq),
            )
        if fixed_starts is not None:
            theta = fixed_starts[:, 2]
        else:
            theta = np.random.default_rng(heading_seq).uniform(-math.pi, math.pi, n)
            theta = np.where(theta >= math.pi, theta - 2 * math.pi, theta)  # rounding guard
        patience = np.random.default_rng(patience_seq).uniform(
            config.patience_min, config.patience_max, n
        )
        return cls(
            world=w,
            config=config,
            seed=s,
            starts=np.column_stack([start_xy, theta]),
            goals=goal_xy,
            patience=patience,
        )

    def with_config(self, config: SimConfig) -> Scenario:
        """The same robots (starts, goals, patience, seed) under another config; no redraw."""
        return dataclasses.replace(self, config=config)

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly record: seed, world name, robot count, starts, goals, patience.

        Floats are Python floats, so ``json`` round-trips them exactly.

        >>> sorted(Scenario.paper(1, seed=3).to_dict())
        ['goals', 'n_robots', 'patience', 'seed', 'starts', 'world']
        """
        return {
            "seed": self.seed,
            "world": self.world.name,
            "n_robots": self.n_robots,
            "starts": self.starts.tolist(),
            "goals": self.goals.tolist(),
            "patience": self.patience.tolist(),
        }

    @classmethod
    def from_dict(
        cls, data: Mapping[str, Any], *, world: World, config: SimConfig = SimConfig()
    ) -> Scenario:
        """Rebuild a scenario from ``to_dict()`` output on ``world`` (whose name must match).

        Unknown or missing keys raise ValueError naming them.
        """
        unknown = sorted(set(data) - _DICT_KEYS)
        if unknown:
            raise ValueError(f"unknown scenario keys: {', '.join(unknown)}")
        missing = sorted({"starts", "goals", "patience"} - set(data))
        if missing:
            raise ValueError(f"missing scenario keys: {', '.join(missing)}")
        if "world" in data and data["world"] != world.name:
            raise ValueError(f"scenario was drawn on world {data['world']!r}, not {world.name!r}")
        sc = cls(
            world=world,
            config=config,
            seed=data.get("seed"),
            starts=data["starts"],
            goals=data["goals"],
            patience=data["patience"],
        )
        if "n_robots" in data and data["n_robots"] != sc.n_robots:
            raise ValueError(f"n_robots is {data['n_robots']} but there are {sc.n_robots} starts")
        return sc


def _scenario_from_state(
    world: World,
    config: SimConfig,
    seed: int | None,
    starts: FloatArray,
    goals: FloatArray,
    patience: FloatArray,
) -> Scenario:
    return Scenario(
        world=world, config=config, seed=seed, starts=starts, goals=goals, patience=patience
    )
