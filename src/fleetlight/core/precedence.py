"""The ``precedence`` resolution policy: a kept passing order per conflict, robots held
at their own critical points, and deadlock repair (beyond the paper, Section 3).

Learnt from coordination_oru (Pecora et al., ICAPS 2018) and action dependency graphs
(Hoenig et al., 2019):

* **Order.** Every pairwise conflict gets a passing order when it is first detected: a
  robot that can no longer stop before the region goes first; if both can, the one that
  arrives there first (distance to the region over its nominal speed), ties by id. The
  order is kept while the conflict lasts and changed only when the follower can no longer
  honour it (it cannot stop before the region any more) or to break a deadlock.
* **Critical point.** A follower is not stopped far away: it drives on until it is within
  its stopping distance of the region (the start of the first of its path segments that
  comes within reach of the leader's remaining path), then it is told STOP. As the leader
  drives on, the region it still has to cross shrinks and the follower moves up.
* **Deadlocks.** The held followers and their leaders form a waits-for graph. A cycle is
  repaired by reversing an order whose new follower can still stop before its region; if
  none can, one robot of the cycle is asked to replan around the region. A robot waiting
  for a robot that will never move (parked at its goal, stale, failed) is asked to replan
  around it, and so is one robot of a head-on pair that stands in each other's way.

The policy is a pure function (:func:`resolve_precedence`) of this update's conflicts,
the robots' motion and the previous orders.
"""

from __future__ import annotations

from fleetlight.core import repairs
from fleetlight.core.conflicts import ConflictSet
from fleetlight.core.passing import (
    Blocks,
    History,
    Motion,
    Pair,
    PairTable,
    PrecedenceDecision,
    Resolution,
    decide_orders,
    holds,
    keep_held,
)


def resolve_precedence(
    conflicts: ConflictSet,
    motion: Motion,
    history: History,
    blocks: Blocks,
    *,
    detour_after: float | None = None,
    max_repairs: int = 16,
) -> PrecedenceDecision:
    """Orders, holds and deadlock repairs for this update's ``conflicts``: the stages
    :func:`decide_orders`, :func:`holds` and ``fleetlight.core.repairs`` in turn.

    Of a jam or a cycle no order reversal can break, a robot asked recently is asked
    again (the coordinator repeats the request only after a while), else the one asked
    longest ago (or never): robots take turns.
    """
    t = PairTable.of(conflicts, motion)
    leader_of, orders, jammed = decide_orders(t, history.orders, blocks)
    r = Resolution(leader_of=leader_of, orders=orders, jammed=jammed, pins=set(history.pinned))
    if history.held:
        index = {name: slot for slot, name in enumerate(t.names)}
        r.was_held = frozenset(index[n] for n in history.held if n in index)
    repairs.break_cycles_ahead(t, r, max_repairs)
    r.held, r.waits, r.stops = holds(t, r.leader_of, jammed)
    keep_held(t, r)
    repairs.repair_jams(t, r, history)
    repairs.go_around_occupants(t, r)
    repairs.yield_to_the_closer(t, r)
    repairs.pass_the_stalled(t, r, history)
    r.rehold(t)
    if detour_after is not None:
        repairs.ask_detours(t, r, detour_after)
    repairs.break_cycles(t, r, history, max_repairs)
    repairs.ask_ahead(t, r, detour_after)
    repairs.defer_for_replans(t, r, history)
    names = t.names
    edges = tuple(
        sorted((str(names[f]), str(names[r.leader_of[k]])) for f, ks in r.waits.items() for k in ks)
    )
    return PrecedenceDecision(
        stop=frozenset(str(names[s]) for s in r.held),
        orders=r.orders,
        pinned=frozenset(p for p in r.pins if p in r.orders),
        critical={str(names[f]): arc for f, arc in r.stops.items()},
        waits=edges,
        deadlocks=tuple(r.deadlocks),
        replans=tuple(r.replans[x] for x in sorted(r.replans)),
    )


class PrecedencePolicy:
    """The ``precedence`` policy as an object (``CoordinatorConfig(policy="precedence")``).

    Unlike zone-queue policies (:class:`~fleetlight.core.resolution.ResolutionPolicy`) it
    decides over the whole fleet's pairwise conflicts at once: a robot may wait at several
    zones, and deadlocks span zones.
    """

    name = "precedence"

    def decide(
        self,
        conflicts: ConflictSet,
        motion: Motion,
        history: History,
        blocks: Blocks,
        *,
        detour_after: float | None = None,
    ) -> PrecedenceDecision:
        return resolve_precedence(conflicts, motion, history, blocks, detour_after=detour_after)

    def __repr__(self) -> str:
        return "PrecedencePolicy()"


__all__ = [
    "Blocks",
    "History",
    "Motion",
    "Pair",
    "PrecedenceDecision",
    "PrecedencePolicy",
    "resolve_precedence",
]
