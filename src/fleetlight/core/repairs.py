"""Deadlock repairs of the ``precedence`` policy, one function per kind, in the order
``precedence.resolve_precedence`` runs them (coordination_oru's re-evaluation and
replanning, Pecora et al. 2018; action dependency graphs, Hoenig et al. 2019).

Each takes this update's :class:`~fleetlight.core.precedence.PairTable` (read only) and
the :class:`~fleetlight.core.precedence.Resolution` so far, and records what it changed
there: orders reversed (pinned, never reversed back), replan requests and the deadlocks
they repair.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from dataclasses import replace

import networkx as nx
import numpy as np

from fleetlight.core._typing import Box, FloatArray
from fleetlight.core.passing import History, Motion, PairTable, Resolution, holds
from fleetlight.core.types import Deadlock, DeadlockKind, ReplanReason, ReplanRequest


def repair_jams(t: PairTable, r: Resolution, history: History) -> None:
    """A head-on jam (two robots in each other's way): both stay held, and one goes
    around the other: the one asked longest ago, so that a detour that did not free the
    way is tried by the other robot next time."""
    names = t.names
    for k in r.jammed:
        sa, sb = t.a[k], t.b[k]
        r.held.add(r.leader_of[k])
        f = _pick((sa, sb), names, history.asked, history.recent)
        rid = str(names[f])
        box = _footprint(t.motion, sb if f == sa else sa, f)
        r.replans.setdefault(
            rid, ReplanRequest(robot_id=rid, avoid=(box,), reason=ReplanReason.HEAD_ON)
        )
        r.deadlocks.append(
            Deadlock(
                robots=tuple(sorted((str(names[sa]), str(names[sb])))),
                kind=DeadlockKind.HEAD_ON,
                repair=f"replan {rid}",
            )
        )


def go_around_occupants(t: PairTable, r: Resolution) -> None:
    """A robot waiting for one that will never move (parked, stale, failed) is asked to
    go around it."""
    names, occ = t.names, t.motion.occupant
    jam_set = set(r.jammed)
    every = t.motion.ask_distance is not None  # ask_ahead on: around every occupant ahead
    for f, ks in sorted(r.waits.items()):
        for k in ks:
            lead = r.leader_of[k]
            if occ[lead] and k not in jam_set:
                rid = str(names[f])
                boxes = _occupant_boxes(t, r, f) if every else (_footprint(t.motion, lead, f),)
                if rid not in r.replans:
                    r.replans[rid] = ReplanRequest(
                        robot_id=rid, avoid=boxes, reason=ReplanReason.OCCUPANT
                    )
                    r.deadlocks.append(
                        Deadlock(
                            robots=(rid, str(names[lead])),
                            kind=DeadlockKind.OCCUPANT,
                            repair=f"replan {rid}",
                        )
                    )


def yield_to_the_closer(t: PairTable, r: Resolution) -> None:
    """A leader that is itself held no longer arrives when its order assumed: like
    coordination_oru's re-evaluation, the closer of two waiting robots goes first, if the
    held leader can still stop before their region (a robot waiting for a waiting robot
    is how chains and gridlocks at pillar gaps start). Moving leaders keep their order,
    so signals do not flicker."""
    occ, hold = t.motion.occupant, t.motion.hold_distance
    jam_set = set(r.jammed)
    yielded = False
    for f, ks in sorted(r.waits.items()):
        for k in ks:
            lead = r.leader_of[k]
            if lead not in r.held or occ[lead] or k in jam_set:
                continue
            ld, fd = t.dist(k, lead), t.dist(k, f)
            if t.key(k) not in r.pins and t.can_stop(lead, ld) and fd + float(hold[f]) < ld:
                r.lead(t, k, f)
                yielded = True
    if yielded:
        r.rehold(t)


def pass_the_stalled(t: PairTable, r: Resolution, history: History) -> None:
    """A leader told GO that stands still (stuck behind something the coordinator does
    not know, or a local-planner freeze): the robot waiting for it goes first, if the
    stalled one can still stop before their region; else it goes around it."""
    names, occ = t.names, t.motion.occupant
    for f, ks in sorted(r.waits.items()):
        for k in ks:
            lead = r.leader_of[k]
            key = t.key(k)
            if str(names[lead]) not in history.stalled or lead in r.held or occ[lead]:
                continue
            if key in r.pins or not t.can_stop(lead, t.dist(k, lead)):
                # it stands where it cannot yield: the waiting robot goes around it
                rid = str(names[f])
                if rid not in r.replans:
                    r.replans[rid] = ReplanRequest(
                        robot_id=rid,
                        avoid=(_footprint(t.motion, lead, f),),
                        reason=ReplanReason.STALLED,
                    )
                    r.deadlocks.append(
                        Deadlock(
                            robots=(rid, str(names[lead])),
                            kind=DeadlockKind.STALLED,
                            repair=f"replan {rid}",
                        )
                    )
            else:
                r.lead(t, k, f)
                r.pins.add(key)
                r.deadlocks.append(
                    Deadlock(
                        robots=(str(names[f]), str(names[lead])),
                        kind=DeadlockKind.STALLED,
                        repair=f"{names[f]} before {names[lead]}",
                    )
                )


def ask_detours(t: PairTable, r: Resolution, detour_after: float) -> None:
    """A long wait behind a moving leader (the two share a lane in opposite directions,
    or for a long stretch): the waiting robot is asked to plan a detour around the region
    the leader still has to cross, if waiting would take longer than ``detour_after``."""
    names = t.names
    jam_followers = {r.follower(t, j) for j in r.jammed}
    for f, ks in sorted(r.waits.items()):
        rid = str(names[f])
        if rid in r.replans or f in jam_followers:
            continue
        req = _detour_for(t, r, rid, ks, detour_after)
        if req is not None:
            r.replans[rid] = req


def _detour_for(
    t: PairTable, r: Resolution, rid: str, ks: Sequence[int], detour_after: float
) -> ReplanRequest | None:
    """A DETOUR request for ``rid`` around the region of the first of its pairs ``ks``
    whose leader, moving (not held, not an occupant), still has more than
    ``detour_after`` seconds of that region to cross at its top speed; else None."""
    m = t.motion
    ends = t.conflicts.region_ends
    for k in ks:
        lead = r.leader_of[k]
        if lead in r.held or m.occupant[lead]:
            continue
        left = float(ends[k, t.side(k, lead)] - m.progress[lead]) / float(m.max_speed[lead])
        if left > detour_after:
            return ReplanRequest(
                robot_id=rid, avoid=(_box(t.conflicts.boxes[k]),), reason=ReplanReason.DETOUR
            )
    return None


def ask_ahead(t: PairTable, r: Resolution, detour_after: float | None) -> None:
    """Replans asked before the STOP they would follow (``Motion.ask_distance``,
    ``CoordinatorConfig.ask_ahead``). A follower not held now, but that would be held
    within its ask distance of its stop, and whose wait there the repairs above would
    answer with a replan, is asked now, while it still drives: around every occupant on
    its remaining path, or, behind a moving leader with more than ``detour_after`` seconds
    of their region left, around that region. Nothing is held and no order changes; the
    request only comes earlier, so that the new path arrives before the robot has to
    stop. Asked once held instead, the robot is stopped and the replan lifts the STOP a
    moment later: a STOP pulse, and the commonest one in the paper world."""
    m = t.motion
    if m.ask_distance is None:
        return
    ahead = PairTable(t.conflicts, replace(m, release_distance=m.ask_distance), t.a, t.b, t.d)
    soon, soon_waits, _ = holds(ahead, r.leader_of, r.jammed)
    names, occ = t.names, m.occupant
    for f in sorted(soon - r.held):
        rid = str(names[f])
        if rid in r.replans:
            continue
        ks = soon_waits[f]
        if any(occ[r.leader_of[k]] for k in ks):
            r.replans[rid] = ReplanRequest(
                robot_id=rid, avoid=_occupant_boxes(t, r, f), reason=ReplanReason.OCCUPANT
            )
            continue
        if detour_after is None:
            continue
        req = _detour_for(t, r, rid, ks, detour_after)
        if req is not None:
            r.replans[rid] = req


def break_cycles_ahead(t: PairTable, r: Resolution, max_repairs: int) -> None:
    """Cycles broken before anyone stops in them (``Motion.ask_distance``, with
    ``CoordinatorConfig.ask_ahead``): robots that would be held within their ask distance
    of their stops, each waiting for the next (four robots meeting at a four-way
    crossing), get the order reversed that :func:`break_cycles` would reverse once they
    stand, while they still drive. Run before the holds. Found only once held, the first
    robots to arrive are stopped, and the repair may release one of them a moment later
    (a STOP pulse); over a wire, where each robot's pose arrives on its own and every
    arrival is an update, that is the order flipping within a tenth of a second. A cycle
    no order reversal can break is left to :func:`break_cycles`."""
    m = t.motion
    if m.ask_distance is None:
        return
    ahead = PairTable(t.conflicts, replace(m, release_distance=m.ask_distance), t.a, t.b, t.d)
    names = t.names
    for _ in range(max_repairs):
        soon, soon_waits, _ = holds(ahead, r.leader_of, r.jammed)
        cycle = _find_cycle(soon, soon_waits, r.leader_of)
        if cycle is None:
            return
        options = [
            (t.dist(k, r.follower(t, k)), str(names[f]), k, f)
            for f, k in cycle
            if t.can_stop(r.leader_of[k], t.dist(k, r.leader_of[k])) and t.key(k) not in r.pins
        ]
        if not options:
            return
        _, fname, k, f = min(options)
        lead = r.leader_of[k]
        r.lead(t, k, f)
        r.pins.add(t.key(k))
        r.deadlocks.append(
            Deadlock(
                robots=tuple(str(names[g]) for g, _ in cycle),
                kind=DeadlockKind.CYCLE,
                repair=f"{fname} before {names[lead]}",
            )
        )


def defer_for_replans(t: PairTable, r: Resolution, history: History) -> None:
    """A robot held only now, and asked in this update to go around a parked robot or a
    long wait (``ReplanReason.OCCUPANT`` / ``DETOUR``, a request not sent before within
    ``replan_retry``), is left to drive for this update if it can still stop before each
    of its regions one reaction later (``Motion.step_reach``, with ``ask_ahead``): its new
    path usually arrives before the next update, and the STOP it would have had is never
    sent (a STOP that the replan lifts a tenth of a second later is a pulse). If the new
    path still meets the region, or none comes, it is held at the next update, the
    request then being a recent one; the invariant holds throughout, since it can stop
    before the region at either update. Robots of a jam stay held."""
    m = t.motion
    if m.step_reach is None:
        return
    names = t.names
    jam = {s for k in r.jammed for s in (t.a[k], t.b[k])}
    kinds = (ReplanReason.OCCUPANT, ReplanReason.DETOUR)
    for f in sorted(r.held - r.was_held - jam):
        rid = str(names[f])
        req = r.replans.get(rid)
        if req is None or req.reason not in kinds or rid in history.recent:
            continue
        ks = r.waits.get(f)
        if not ks or m.occupant[f]:
            continue  # held for no pair of its own (a jam's leader): it stays held
        if any(t.dist(k, f) <= float(m.stop_distance[f] + m.step_reach[f]) for k in ks):
            continue
        r.held.discard(f)
        del r.waits[f]


def _occupant_boxes(t: PairTable, r: Resolution, f: int) -> tuple[Box, ...]:
    """The footprints ``f`` must keep out of to pass every occupant on its remaining path
    (every occupant it follows in a conflict, near or far, each once, by slot): going
    around the nearest one only, its new path may meet the next, and its replan around
    that one the first again."""
    occ = t.motion.occupant
    leads = sorted({lead for k, lead in r.leader_of.items() if occ[lead] and t.other(k, lead) == f})
    return tuple(_footprint(t.motion, lead, f) for lead in leads)


def break_cycles(t: PairTable, r: Resolution, history: History, max_repairs: int) -> None:
    """Cycles of held robots, each waiting for the next: reverse the order whose new
    follower (the current leader) can still stop before its region, preferring the
    waiting robot closest to its region; if none can, one robot goes around the others
    (coordination_oru's repair), the one asked longest ago so that attempts take turns."""
    names = t.names
    for _ in range(max_repairs):
        cycle = _find_cycle(r.held, r.waits, r.leader_of)
        if cycle is None:
            break
        robots = tuple(str(names[f]) for f, _ in cycle)
        options = []
        for f, k in cycle:
            lead = r.leader_of[k]
            if t.can_stop(lead, t.dist(k, lead)) and t.key(k) not in r.pins:
                options.append((t.dist(k, r.follower(t, k)), str(names[f]), k, f))
        if options:
            _, fname, k, f = min(options)
            lead = r.leader_of[k]
            r.lead(t, k, f)
            r.pins.add(t.key(k))
            r.deadlocks.append(
                Deadlock(
                    robots=robots, kind=DeadlockKind.CYCLE, repair=f"{fname} before {names[lead]}"
                )
            )
            r.rehold(t)
            continue
        f = _pick([g for g, _ in cycle], names, history.asked, history.recent)
        rid = str(names[f])
        others = [g for g, _ in cycle if g != f]
        r.replans.setdefault(
            rid,
            ReplanRequest(
                robot_id=rid,
                avoid=tuple(_footprint(t.motion, g, f) for g in others),
                reason=ReplanReason.CYCLE,
            ),
        )
        r.deadlocks.append(Deadlock(robots=robots, kind=DeadlockKind.CYCLE, repair=f"replan {rid}"))
        break


def _find_cycle(
    held: set[int], waits: Mapping[int, list[int]], leader_of: Mapping[int, int]
) -> list[tuple[int, int]] | None:
    """A cycle of held robots each waiting for the next, as (follower, pair) edges; the
    one through the smallest slots first, so that repairs are deterministic."""
    edges = [
        (f, lead, k)
        for f, ks in waits.items()
        for k in ks
        if (lead := leader_of[k]) in held and f != lead
    ]
    core = _cyclic_core(edges) if edges else set()
    if not core:
        return None  # the usual case: no graph to build
    found = _core_cycle(tuple(e for e in edges if e[0] in core and e[1] in core))
    return None if found is None else list(found)


@functools.lru_cache(maxsize=64)
def _core_cycle(edges: tuple[tuple[int, int, int], ...]) -> tuple[tuple[int, int], ...] | None:
    """:func:`_find_cycle`'s search over the cyclic core's ``edges`` (follower, leader,
    pair), in order. Cached: a jam that stands keeps the same waits update after update,
    and networkx's search over a graph view costs a few hundred microseconds each time."""
    graph = nx.DiGraph()
    for f, lead, k in edges:
        graph.add_edge(f, lead, pair=k)
    for comp in sorted(nx.strongly_connected_components(graph), key=min):
        if len(comp) < 2:
            continue
        sub = graph.subgraph(comp)
        cycle = nx.find_cycle(sub, source=min(comp))
        return tuple((int(u), int(sub.edges[u, v]["pair"])) for u, v in cycle)
    return None


def _cyclic_core(edges: Sequence[tuple[int, int, int]]) -> set[int]:
    """The nodes of the directed graph of ``edges`` (u, v, _) left after peeling off, in
    turn, nodes that nothing points at and nodes that point at nothing (Kahn, both ways):
    every node on a cycle, and those between cycles. Empty: no cycle. The cycle search
    then builds its graph over these only (a few robots, where the waits are hundreds)."""
    succ: dict[int, list[int]] = {}
    pred: dict[int, list[int]] = {}
    for u, v, _ in edges:
        succ.setdefault(u, []).append(v)
        pred.setdefault(v, []).append(u)
        succ.setdefault(v, [])
        pred.setdefault(u, [])
    alive = set(succ)
    for ins, outs in ((pred, succ), (succ, pred)):
        degree = {n: sum(1 for m in ins[n] if m in alive) for n in alive}
        free = [n for n, d in degree.items() if d == 0]
        while free:
            n = free.pop()
            alive.discard(n)
            for m in outs[n]:
                if m in alive:
                    degree[m] -= 1
                    if degree[m] == 0:
                        free.append(m)
    return alive


def _pick(
    slots: Sequence[int],
    names: tuple[str | None, ...],
    asked: Mapping[str, float],
    recent: frozenset[str],
) -> int:
    """The robot of ``slots`` to ask for a replan: one asked so recently that its replan
    may still be under way (asked again), else the one asked longest ago (or never)."""
    busy = [x for x in slots if str(names[x]) in recent]
    if busy:
        return min(busy, key=lambda x: str(names[x]))
    return min(slots, key=lambda x: (asked.get(str(names[x]), -np.inf), str(names[x])))


def _box(b: FloatArray) -> Box:
    return (float(b[0]), float(b[1]), float(b[2]), float(b[3]))


def _footprint(motion: Motion, obstacle: int, mover: int) -> Box:
    """The box ``mover``'s centre must keep out of to pass ``obstacle``."""
    x, y = motion.position[obstacle]
    r = float(motion.radius[obstacle] + motion.radius[mover])
    return (float(x - r), float(y - r), float(x + r), float(y + r))


__all__ = [
    "ask_ahead",
    "ask_detours",
    "break_cycles",
    "break_cycles_ahead",
    "defer_for_replans",
    "go_around_occupants",
    "pass_the_stalled",
    "repair_jams",
    "yield_to_the_closer",
]
