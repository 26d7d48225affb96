"""The deadlock repair's cycle search (``repairs._find_cycle``): a cycle of held robots,
each waiting for the next, found over the wait graph's cyclic core, the one through the
smallest slots first; cached per core, so a jam that stands costs one search."""

from __future__ import annotations

import numpy as np
import pytest

from fleetlight.core import repairs


def _wait_graph(
    rng: np.random.Generator,
) -> tuple[set[int], dict[int, list[int]], dict[int, int]]:
    """Random robots (slots) waiting on pairs (one leader each); some leaders not held."""
    n = int(rng.integers(2, 25))
    held = {int(x) for x in rng.choice(n, size=int(rng.integers(1, n + 1)), replace=False)}
    waits: dict[int, list[int]] = {}
    leader_of: dict[int, int] = {}
    pair = 0
    for f in sorted(held):
        for _ in range(int(rng.integers(0, 4))):
            leader_of[pair] = int(rng.integers(0, n))
            waits.setdefault(f, []).append(pair)
            pair += 1
    return held, waits, leader_of


def _is_cycle(
    cycle: list[tuple[int, int]],
    held: set[int],
    waits: dict[int, list[int]],
    leader_of: dict[int, int],
) -> bool:
    robots = [f for f, _ in cycle]
    return (
        len(cycle) >= 2
        and len(set(robots)) == len(robots)
        and all(f in held and k in waits[f] for f, k in cycle)
        and all(leader_of[k] == robots[(i + 1) % len(cycle)] for i, (_, k) in enumerate(cycle))
    )


def _has_cycle(held: set[int], waits: dict[int, list[int]], leader_of: dict[int, int]) -> bool:
    """Whether any cycle of held robots exists (depth-first, colours)."""
    succ = {f: [leader_of[k] for k in ks if leader_of[k] in held and leader_of[k] != f]
            for f, ks in waits.items()}  # fmt: skip
    colour: dict[int, int] = {}

    def visit(u: int) -> bool:
        colour[u] = 1
        for v in succ.get(u, []):
            if colour.get(v) == 1 or (v not in colour and visit(v)):
                return True
        colour[u] = 2
        return False

    return any(u not in colour and visit(u) for u in sorted(succ))


@pytest.mark.parametrize("seed", range(4))
def test_the_cycle_found_is_a_cycle_of_waits_and_found_whenever_one_exists(seed: int) -> None:
    rng = np.random.default_rng(seed)
    found = 0
    for _ in range(300):
        held, waits, leader_of = _wait_graph(rng)
        cycle = repairs._find_cycle(held, waits, leader_of)
        assert (cycle is not None) == _has_cycle(held, waits, leader_of)
        if cycle is not None:
            found += 1
            assert _is_cycle(cycle, held, waits, leader_of)
    assert found > 20


def test_a_standing_jam_is_searched_once_with_the_same_answer() -> None:
    held = {0, 1, 2, 3}
    waits = {0: [10], 1: [11], 2: [12], 3: [13]}
    leader_of = {10: 1, 11: 2, 12: 0, 13: 2}  # 0 -> 1 -> 2 -> 0, and 3 waits on the cycle
    repairs._core_cycle.cache_clear()
    first = repairs._find_cycle(held, waits, leader_of)
    again = repairs._find_cycle(set(held), dict(waits), dict(leader_of))
    assert first == again == [(0, 10), (1, 11), (2, 12)]
    assert first is not again  # callers get lists of their own
    info = repairs._core_cycle.cache_info()
    assert (info.hits, info.misses) == (1, 1)
