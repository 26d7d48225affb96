"""RELEASE zones answered first come, first served (VDA 5050 3.0, zone requests).

A robot that wants to enter a RELEASE zone lists an ``ACCESS`` request for it in
``state.zoneRequests``; fleet control answers on ``responses``: ``GRANTED`` (enter),
``QUEUED`` (wait: someone else holds it), ``REJECTED`` (no such RELEASE zone, or a
``REPLANNING`` request: fleetlight does not coordinate replanning zones) or ``REVOKED``
(the zone was withdrawn by a new zone set). The robot keeps a granted request while it is
inside and removes it after leaving: that releases the grant.

The queue is the core's static-zone bookkeeping (:func:`fleetlight.core.static_zones.
resolve_static`): ordered by when each request was first seen (ties by robot id), one robot
at a time unless the zone declares the pair of robot ids compatible, nobody overtakes a
waiting robot, and a robot found inside the zone is granted at once. A robot whose link
broke keeps its request (and its grant) until it removes it itself: it may still stand in
the zone. Leases (``leaseExpiry``) are not used: a grant lasts until the request goes.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fleetlight.adapters.vda5050.messages import ZoneRequest, ZoneResponse
from fleetlight.core.static_zones import StaticZone, StaticZoneState, Visitor, resolve_static
from fleetlight.core.types import Signal

__all__ = ["ReleaseZone", "ZoneBook", "answer_requests", "release_zones", "static_zones"]

ZoneKey = tuple[str, str]
"""(zoneSetId, zoneId)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class ReleaseZone:
    """One RELEASE zone of a zone set."""

    zone_set_id: str
    zone_id: str
    map_id: str
    vertices: tuple[tuple[float, float], ...]
    """Polygon (metres, the map's frame), at least three vertices."""
    compatible: tuple[tuple[str, str], ...] = ()
    """Pairs of robot ids (``"<manufacturer>/<serialNumber>"``) that may be inside together."""

    @property
    def key(self) -> ZoneKey:
        return (self.zone_set_id, self.zone_id)

    def shape(self) -> StaticZone:
        """The zone as the core's :class:`StaticZone` (approach area = the zone itself)."""
        return _shape(self)


@functools.lru_cache(maxsize=1024)
def _shape(zone: ReleaseZone) -> StaticZone:
    return StaticZone(
        zone_id=f"{zone.zone_set_id}/{zone.zone_id}",
        polygon=zone.vertices,
        approach=zone.vertices,
        compatible=zone.compatible,
    )


def release_zones(
    zone_set: Mapping[str, Any], compatible: Mapping[str, Iterable[tuple[str, str]]] | None = None
) -> tuple[ReleaseZone, ...]:
    """The RELEASE zones of a ``zoneSet`` object (the ``zoneSet`` field of a zoneSet
    message, already validated); other zone types are not fleetlight's business.
    ``compatible``: per zoneId, pairs of robot ids that may share it."""
    compatible = compatible or {}
    out = []
    for z in zone_set["zones"]:
        if z["zoneType"] != "RELEASE":
            continue
        out.append(
            ReleaseZone(
                zone_set_id=str(zone_set["zoneSetId"]),
                zone_id=str(z["zoneId"]),
                map_id=str(zone_set["mapId"]),
                vertices=tuple((float(v["x"]), float(v["y"])) for v in z["vertices"]),
                compatible=tuple((str(a), str(b)) for a, b in compatible.get(str(z["zoneId"]), ())),
            )
        )
    return tuple(out)


def static_zones(zones: Iterable[ReleaseZone], approach_margin: float) -> list[StaticZone]:
    """RELEASE zones as position-based static zones for the coordinator
    (``Coordinator(static_zones=...)``), for robots that do not send zone requests: the
    approach area is the zone's bounding box grown by ``approach_margin`` (metres)."""
    out = []
    for z in zones:
        xy = np.asarray(z.vertices, dtype=np.float64)
        lo, hi = xy.min(axis=0) - approach_margin, xy.max(axis=0) + approach_margin
        out.append(
            StaticZone(
                zone_id=f"{z.zone_set_id}/{z.zone_id}",
                polygon=z.vertices,
                approach=((lo[0], lo[1]), (hi[0], lo[1]), (hi[0], hi[1]), (lo[0], hi[1])),
                compatible=z.compatible,
            )
        )
    return out


@dataclass(frozen=True, slots=True, kw_only=True)
class _Answered:
    grant: str
    at: float


@dataclass(frozen=True, slots=True, kw_only=True)
class ZoneBook:
    """The bookkeeping between updates (pure value; :func:`answer_requests` returns the next)."""

    zones: Mapping[ZoneKey, ReleaseZone] = field(default_factory=dict)
    queues: Mapping[ZoneKey, StaticZoneState] = field(default_factory=dict)
    answered: Mapping[tuple[str, str], _Answered] = field(default_factory=dict)
    """(robot id, requestId) -> the last answer sent, and when."""

    def with_zones(self, zones: Iterable[ReleaseZone], replace_set: str | None = None) -> ZoneBook:
        """The book with ``zones`` added; ``replace_set`` drops that zone set's old zones."""
        kept = {k: z for k, z in self.zones.items() if replace_set is None or k[0] != replace_set}
        kept.update({z.key: z for z in zones})
        return ZoneBook(zones=kept, queues=self.queues, answered=self.answered)

    def granted(self) -> dict[ZoneKey, frozenset[str]]:
        """Robots holding each zone."""
        return {k: q.granted for k, q in self.queues.items()}


def answer_requests(
    book: ZoneBook,
    requests: Mapping[str, Sequence[ZoneRequest]],
    positions: Mapping[str, tuple[str, tuple[float, float]]],
    *,
    now: float,
    resend_after: float,
) -> tuple[ZoneBook, dict[str, list[ZoneResponse]]]:
    """One round: every robot's current zone requests in, the responses to send out.

    ``positions``: robot id -> (mapId, (x, y)) in the map's frame (a robot inside a zone
    is granted at once). A response goes out when the answer to a request changes, and a
    GRANTED again when the robot still reports the request as REQUESTED ``resend_after``
    seconds later (the first response was lost). ``now`` is any monotonic clock (s).
    """
    out: dict[str, list[ZoneResponse]] = {}
    decided: dict[tuple[str, str], str] = {}
    visitors: dict[ZoneKey, list[Visitor]] = {}
    wanted: dict[tuple[str, str], ZoneKey] = {}
    for rid in sorted(requests):
        for r in requests[rid]:
            if r.status in ("REVOKED", "EXPIRED"):
                continue  # the robot gave it up: as if removed
            key = (r.zone_set_id, r.zone_id)
            if r.request_type != "ACCESS" or key not in book.zones:
                prior = book.answered.get((rid, r.request_id))
                held = prior is not None and prior.grant in ("GRANTED", "REVOKED")
                decided[(rid, r.request_id)] = "REVOKED" if held else "REJECTED"
                continue
            wanted[(rid, r.request_id)] = key
            zone = book.zones[key]
            here = positions.get(rid)
            inside = False
            if here is not None and here[0] == zone.map_id:
                xy = np.array([here[1]], dtype=np.float64)
                inside = bool(zone.shape().contains(xy)[0][0])
            if not any(v.robot_id == rid for v in visitors.get(key, [])):
                visitors.setdefault(key, []).append(
                    Visitor(robot_id=rid, stamp=now, intent=rid, inside=inside)
                )
    queues: dict[ZoneKey, StaticZoneState] = {}
    for key, zone in book.zones.items():
        vs = visitors.get(key, [])
        if not vs:
            continue
        signals, queues[key], _ = resolve_static(
            zone.shape(), book.queues.get(key, StaticZoneState()), vs
        )
        for (rid, req_id), k in wanted.items():
            if k == key:
                decided[(rid, req_id)] = "GRANTED" if signals[rid] is Signal.GO else "QUEUED"
    status = {(rid, r.request_id): r.status for rid, rs in requests.items() for r in rs}
    answered: dict[tuple[str, str], _Answered] = {}
    for (rid, req_id), grant in decided.items():
        last = book.answered.get((rid, req_id))
        resend = (
            last is not None
            and grant == "GRANTED"
            and status.get((rid, req_id)) == "REQUESTED"
            and now - last.at >= resend_after
        )
        if last is None or last.grant != grant or resend:
            out.setdefault(rid, []).append(ZoneResponse(request_id=req_id, grant_type=grant))
            answered[(rid, req_id)] = _Answered(grant=grant, at=now)
        else:
            answered[(rid, req_id)] = last
    return ZoneBook(zones=book.zones, queues=queues, answered=answered), out
