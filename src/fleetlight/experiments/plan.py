"""What a sweep runs: robot counts x trials x systems, and every trial's seed (paper, Sec. 4).

A *system* is what drives the robots: ``decentralized`` (no coordinator), or ``hybrid`` with
one of the coordinator's resolution policies (``hybrid-paper``, the paper's system, and
``hybrid-precedence``). The design is paired: trial ``i`` with ``n`` robots uses the same seed,
hence the same starts, goals and patience, in every system. Seeds are derived from
``(base_seed, n, i)`` with numpy's seed hashing::

    seed = SeedSequence(entropy=base_seed, spawn_key=(n, i)).generate_state(1)[0]

a 32-bit integer. ``spawn_key`` is numpy's documented way to derive independent child streams,
so trials do not share random streams however the counts and indices line up, and extending a
sweep (more trials, more robot counts, another system) leaves the seeds of the trials already
run unchanged.

Trial keys name the system, the robot count and the trial: ``hybrid-precedence-n05-t0003``.
Sweeps written before policies existed used ``hybrid-n05-t0003`` for the paper's system;
:func:`canonical_key` reads those as ``hybrid-paper-n05-t0003``.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from fleetlight.core.config import CoordinatorConfig
from fleetlight.core.guidance import GuidanceConfig
from fleetlight.sim.results import Mode

__all__ = [
    "DECENTRALIZED",
    "GUIDED",
    "HYBRID_PAPER",
    "HYBRID_PRECEDENCE",
    "PAPER_SYSTEMS",
    "SEED_RULE",
    "STUDY_SYSTEMS",
    "SweepPlan",
    "System",
    "TrialSpec",
    "canonical_key",
    "ordered",
    "parse_guidance",
    "parse_key",
    "parse_modes",
    "parse_policies",
    "parse_robot_counts",
    "parse_systems",
    "systems_from",
    "trial_seed",
]

SEED_RULE = (
    "numpy.random.SeedSequence(entropy=base_seed, spawn_key=(n_robots, trial)).generate_state(1)[0]"
)
"""The seed derivation, as recorded in every manifest."""

MAX_ROBOTS = 1000
"""Upper bound on a robot count from the command line (a typo guard, not a model limit)."""

GUIDED = "guided"
"""The suffix of a system with traffic-flow guidance on: ``hybrid-precedence-guided``."""
PAPER_POLICY = "paper"
"""The policy of the paper's hybrid system; legacy ``hybrid`` records ran it."""


def _check_policy(name: str) -> str:
    # The coordinator's config is the authority on policy names.
    try:
        CoordinatorConfig(policy=name)
    except ValueError:
        from fleetlight.core.config import POLICIES

        known = ", ".join(POLICIES)
        raise ValueError(f"unknown policy {name!r}; known: {known}") from None
    return name


@dataclass(frozen=True, slots=True)
class System:
    """One system of the study: a mode and, in hybrid mode, the coordinator's policy.

    >>> System(Mode.HYBRID, "precedence").name
    'hybrid-precedence'
    >>> System.parse("hybrid") == System(Mode.HYBRID, "paper")
    True
    """

    mode: Mode
    policy: str | None = None
    """The coordinator's resolution policy; None exactly when decentralized."""
    guidance: bool = False
    """Traffic-flow guidance on (:mod:`fleetlight.core.guidance`, default config)."""

    def __post_init__(self) -> None:
        if self.mode is Mode.DECENTRALIZED and self.policy is not None:
            raise ValueError(f"decentralized runs no coordinator, so no policy ({self.policy!r})")
        if self.mode is Mode.HYBRID:
            if self.policy is None:
                raise ValueError("a hybrid system needs a policy, e.g. 'paper'")
            _check_policy(self.policy)

    @property
    def name(self) -> str:
        """``decentralized``, ``hybrid-paper``, ``hybrid-precedence``, with ``-guided`` when
        guidance is on: keys, tables, files."""
        base = self.mode.value if self.policy is None else f"{self.mode.value}-{self.policy}"
        return f"{base}-{GUIDED}" if self.guidance else base

    @property
    def label(self) -> str:
        """For figures and prose: ``Hybrid (paper)``, ``Decentralized + guidance``."""
        text = self.mode.value.capitalize()
        text = text if self.policy is None else f"{text} ({self.policy})"
        return f"{text} + guidance" if self.guidance else text

    def guidance_config(self, config: GuidanceConfig | None = None) -> GuidanceConfig | None:
        """The guidance this system runs with: ``config`` (the run config's ``[guidance]``
        table; default: :class:`GuidanceConfig`'s defaults) when on, None when off."""
        if not self.guidance:
            return None
        return GuidanceConfig() if config is None else config

    @property
    def is_paper(self) -> bool:
        """One of the paper's two systems (hybrid with the paper's policy, decentralized)."""
        return self.policy in (None, PAPER_POLICY)

    @classmethod
    def parse(cls, text: str) -> System:
        """``"decentralized"``, ``"hybrid-<policy>"``, or ``"hybrid"`` (= ``hybrid-paper``)."""
        name = text.strip().lower()
        guided = name.endswith(f"-{GUIDED}")
        if guided:
            name = name[: -len(GUIDED) - 1]
        mode_text, _, policy = name.partition("-")
        mode = Mode.parse(mode_text)
        if mode is Mode.DECENTRALIZED:
            if policy:
                raise ValueError(f"unknown system {text!r}: decentralized has no policy")
            return cls(mode, guidance=guided)
        return cls(mode, _check_policy(policy) if policy else PAPER_POLICY, guidance=guided)

    def __str__(self) -> str:
        return self.name


HYBRID_PAPER = System(Mode.HYBRID, "paper")
HYBRID_PRECEDENCE = System(Mode.HYBRID, "precedence")
DECENTRALIZED = System(Mode.DECENTRALIZED)
PAPER_SYSTEMS = (HYBRID_PAPER, DECENTRALIZED)
"""The paper's two systems (its Section 4 study)."""
STUDY_SYSTEMS = (HYBRID_PAPER, HYBRID_PRECEDENCE, DECENTRALIZED)
"""The paper's two systems and the precedence policy: what ``fleetlight reproduce`` runs."""


def trial_seed(base_seed: int, n_robots: int, trial: int) -> int:
    """The seed of trial ``trial`` (0-based) with ``n_robots`` robots; same in every system.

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


def _key(system: System, n_robots: int, trial: int) -> str:
    return f"{system.name}-n{n_robots:02d}-t{trial:04d}"


_KEY = re.compile(r"^(?P<system>[a-z]+(?:-[a-z]+)?(?:-guided)?)-n(?P<n>\d+)-t(?P<t>\d+)$")


def parse_key(key: str) -> tuple[System, int, int]:
    """``(system, n_robots, trial)`` of a trial key; legacy ``hybrid-...`` is hybrid-paper.

    >>> parse_key("hybrid-n08-t0017")[0].name
    'hybrid-paper'
    """
    m = _KEY.match(key)
    if m is None:
        raise ValueError(f"not a trial key: {key!r}")
    return System.parse(m.group("system")), int(m.group("n")), int(m.group("t"))


def canonical_key(key: str) -> str:
    """The key in today's spelling (``hybrid-n08-t0017`` -> ``hybrid-paper-n08-t0017``);
    keys that are not trial keys come back unchanged."""
    try:
        system, n, t = parse_key(key)
    except ValueError:
        return key
    return _key(system, n, t)


@dataclass(frozen=True, slots=True, kw_only=True)
class TrialSpec:
    """One simulation to run: robot count, trial index, system and its derived seed."""

    n_robots: int
    trial: int
    system: System
    seed: int

    @property
    def mode(self) -> Mode:
        return self.system.mode

    @property
    def policy(self) -> str | None:
        return self.system.policy

    @property
    def key(self) -> str:
        """File-name-safe unique key, e.g. ``hybrid-precedence-n08-t0017``."""
        return _key(self.system, self.n_robots, self.trial)


@dataclass(frozen=True, slots=True, kw_only=True)
class SweepPlan:
    """A full factorial sweep: every robot count x every trial index x every system."""

    robot_counts: tuple[int, ...]
    trials: int
    """Trials per robot count and system."""
    systems: tuple[System, ...] = PAPER_SYSTEMS
    base_seed: int = 0

    def __post_init__(self) -> None:
        if not self.robot_counts or any(n < 1 for n in self.robot_counts):
            raise ValueError(f"robot counts must be >= 1, got {list(self.robot_counts)}")
        if self.trials < 1:
            raise ValueError(f"trials must be >= 1, got {self.trials}")
        if not self.systems:
            raise ValueError("at least one system is needed")
        if len(set(self.systems)) != len(self.systems):
            raise ValueError(f"systems repeat: {[s.name for s in self.systems]}")
        if self.base_seed < 0:
            raise ValueError(f"the base seed must be >= 0, got {self.base_seed}")

    def specs(self) -> list[TrialSpec]:
        """Every trial of the sweep, largest robot counts first.

        Big trials first so that the slowest work starts early and the pool does not end on
        a long tail (longest-processing-time-first); a trial's systems are adjacent.
        """
        return [
            TrialSpec(n_robots=n, trial=i, system=s, seed=trial_seed(self.base_seed, n, i))
            for n in sorted(set(self.robot_counts), reverse=True)
            for i in range(self.trials)
            for s in self.systems
        ]

    def keys(self) -> set[str]:
        return {s.key for s in self.specs()}

    def to_dict(self) -> dict[str, object]:
        return {
            "robot_counts": sorted(set(self.robot_counts)),
            "trials": self.trials,
            "systems": [s.name for s in self.systems],
            "modes": sorted({s.mode.value for s in self.systems}),
            "base_seed": self.base_seed,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> SweepPlan:
        """The plan recorded in a manifest; a legacy plan (``modes`` only) ran the paper's
        policy."""
        if "systems" in d:
            systems = tuple(System.parse(str(s)) for s in d["systems"])
        else:
            systems = systems_from(tuple(Mode.parse(str(m)) for m in d["modes"]), (PAPER_POLICY,))
        return cls(
            robot_counts=tuple(int(n) for n in d["robot_counts"]),
            trials=int(d["trials"]),
            systems=systems,
            base_seed=int(d.get("base_seed", 0)),
        )


def systems_from(
    modes: Sequence[Mode], policies: Sequence[str], guidance: Sequence[bool] = (False,)
) -> tuple[System, ...]:
    """Hybrid once per policy (in the order given), then decentralized, for the modes given;
    each once per guidance setting of ``guidance`` (off before on when both).

    >>> [s.name for s in systems_from((Mode.DECENTRALIZED, Mode.HYBRID), ("paper", "precedence"))]
    ['hybrid-paper', 'hybrid-precedence', 'decentralized']
    >>> [s.name for s in systems_from((Mode.DECENTRALIZED,), (), (False, True))]
    ['decentralized', 'decentralized-guided']
    """
    if Mode.HYBRID in modes and not policies:
        raise ValueError("hybrid needs at least one policy")
    if not guidance:
        raise ValueError("at least one guidance setting is needed")
    out: list[System] = []
    settings = list(dict.fromkeys(guidance))
    if Mode.HYBRID in modes:
        out += [System(Mode.HYBRID, p, g) for p in dict.fromkeys(policies) for g in settings]
    if Mode.DECENTRALIZED in modes:
        out += [System(Mode.DECENTRALIZED, None, g) for g in settings]
    return tuple(out)


def parse_guidance(text: str) -> tuple[bool, ...]:
    """Parse ``"on,off"`` (also ``true/false``, ``1/0``) into distinct settings, in order.

    >>> parse_guidance("off,on")
    (False, True)
    """
    words = {"on": True, "true": True, "1": True, "off": False, "false": False, "0": False}
    out: list[bool] = []
    for name in _names(text, "guidance setting"):
        if name.lower() not in words:
            raise ValueError(f"unknown guidance setting {name!r}: use on, off or on,off")
        out.append(words[name.lower()])
    return tuple(dict.fromkeys(out))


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


def _names(text: str, what: str) -> list[str]:
    names: list[str] = []
    for part in text.split(","):
        name = part.strip()
        if not name:
            raise ValueError(f"empty {what} in {text!r}")
        if name not in names:
            names.append(name)
    return names


def parse_modes(text: str) -> tuple[Mode, ...]:
    """Parse ``"hybrid,decentralized"`` into distinct modes, in order; ValueError if bad."""
    return tuple(dict.fromkeys(Mode.parse(n) for n in _names(text, "mode")))


def parse_policies(text: str) -> tuple[str, ...]:
    """Parse ``"paper,precedence"`` into distinct policy names, in order; ValueError if bad."""
    return tuple(_check_policy(n.lower()) for n in _names(text, "policy"))


def parse_systems(text: str) -> tuple[System, ...]:
    """Parse ``"decentralized,hybrid-paper,hybrid-precedence"``; ValueError if bad."""
    return tuple(dict.fromkeys(System.parse(n) for n in _names(text, "system")))


def ordered(systems: Iterable[System]) -> list[System]:
    """Systems in the study's order: hybrid-paper, other hybrids by name, decentralized."""

    def rank(s: System) -> tuple[int, str]:
        if s == HYBRID_PAPER:
            return (0, "")
        return (2, s.name) if s.mode is Mode.DECENTRALIZED else (1, s.name)

    return sorted(set(systems), key=rank)
