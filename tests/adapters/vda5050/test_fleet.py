"""The pure VDA 5050 fleet (``fleet.Vda5050Fleet``) driven by messages and ticks alone:
no broker, no threads, every time passed in."""

from __future__ import annotations

import json

from fleetlight.adapters.vda5050.config import Vda5050Config
from fleetlight.adapters.vda5050.fleet import REFRESH_EVERY, Vda5050Fleet
from fleetlight.core.types import Signal, SignalMap
from fleetlight.service.transport import Arrival, Refusal, Tick

from .states import T0, iso, state

TOPIC = "vda5050/v3/KIT/0001"
RID = "KIT/0001"


def encoded(**over: object) -> bytes:
    return json.dumps(state(**over)).encode()


def tick(now: float, signal: Signal, *, final: bool = False) -> Tick:
    return Tick(
        now=now, signals={RID: signal}, result=SignalMap({RID: signal}), zones=(), final=final
    )


def standing(**over: object) -> bytes:
    return encoded(driving=False, velocity={"vx": 0.0, "vy": 0.0, "omega": 0.0}, **over)


def test_a_state_becomes_one_arrival_of_its_robot_at_its_position() -> None:
    fleet = Vda5050Fleet(Vda5050Config())
    (item,) = fleet.receive(f"{TOPIC}/state", encoded(), received=3.0)
    assert isinstance(item, Arrival)
    assert (item.report.robot_id, item.report.position, item.received) == (RID, (1.0, 2.0), 3.0)
    assert item.source == "vda5050"
    assert fleet.robots() == {RID}


def test_broken_json_is_refused_naming_the_robot_and_a_good_state_recovers() -> None:
    fleet = Vda5050Fleet(Vda5050Config(), name="agvs")
    (bad,) = fleet.receive(f"{TOPIC}/state", b'{"headerId":', received=1.0)
    assert isinstance(bad, Refusal)
    assert (bad.robot_id, bad.problem.field, bad.source) == (RID, "(message)", "agvs")
    assert fleet.refused == 1
    (good,) = fleet.receive(f"{TOPIC}/state", encoded(), received=2.0)
    assert isinstance(good, Arrival)


def test_a_state_older_than_the_last_is_refused_on_its_timestamp() -> None:
    fleet = Vda5050Fleet(Vda5050Config())
    fleet.receive(f"{TOPIC}/state", encoded(timestamp=iso(T0 + 5)), received=1.0)
    (item,) = fleet.receive(f"{TOPIC}/state", encoded(timestamp=iso(T0)), received=2.0)
    assert isinstance(item, Refusal)
    assert item.problem.field == "timestamp"


def test_messages_of_other_interfaces_and_manufacturers_are_ignored() -> None:
    fleet = Vda5050Fleet(Vda5050Config(manufacturers=("ACME",)))
    assert fleet.receive(f"{TOPIC}/state", encoded(), received=1.0) == []
    assert fleet.receive("other/v3/ACME/1/state", encoded(), received=1.0) == []
    assert fleet.robots() == frozenset()


def test_a_robot_heard_only_by_its_connection_is_not_commanded() -> None:
    fleet = Vda5050Fleet(Vda5050Config())
    online = {
        "headerId": 0, "timestamp": iso(T0), "version": "3.0.0", "manufacturer": "KIT",
        "serialNumber": "0001", "connectionState": "ONLINE",
    }  # fmt: skip
    assert fleet.receive(f"{TOPIC}/connection", json.dumps(online).encode(), received=1.0) == []
    assert fleet.connection(RID) == "ONLINE"
    assert fleet.tick(tick(2.0, Signal.STOP), now=2.0, now_wall=T0) == ([], [])


def test_stop_sends_one_valid_start_pause_resent_with_its_id_until_confirmed() -> None:
    cfg = Vda5050Config(resend_after=1.0)
    fleet = Vda5050Fleet(cfg)
    fleet.receive(f"{TOPIC}/state", encoded(), received=1.0)
    _, (first,) = fleet.tick(tick(1.0, Signal.STOP), now=1.0, now_wall=T0)
    assert first.topic == f"{TOPIC}/instantActions"
    assert json.loads(first.payload) == first.message
    assert first.payload == json.dumps(first.message, separators=(",", ":"))
    (action,) = first.message["actions"]
    assert (action["actionType"], first.message["headerId"]) == ("startPause", 0)
    assert fleet.tick(tick(1.5, Signal.STOP), now=1.5, now_wall=T0)[1] == []
    _, (again,) = fleet.tick(tick(2.0, Signal.STOP), now=2.0, now_wall=T0)
    assert again.message["actions"][0]["actionId"] == action["actionId"]
    assert again.message["headerId"] == 1
    assert (fleet.commands_sent, fleet.resends) == (2, 1)
    done = [{"actionId": action["actionId"], "actionStatus": "FINISHED"}]
    fleet.receive(
        f"{TOPIC}/state",
        encoded(timestamp=iso(T0 + 1), paused=True, instantActionStates=done),
        received=2.5,
    )
    assert fleet.confirmed == 1
    assert fleet.tick(tick(4.0, Signal.STOP), now=4.0, now_wall=T0)[1] == []
    _, (go,) = fleet.tick(tick(4.5, Signal.GO), now=4.5, now_wall=T0)
    assert go.message["actions"][0]["actionType"] == "stopPause"


def test_an_unconfirmed_stop_is_judged_refused_and_marked_on_the_report() -> None:
    fleet = Vda5050Fleet(Vda5050Config(resend_after=1.0, confirm_within=3.0))
    fleet.receive(f"{TOPIC}/state", standing(), received=0.0)
    fleet.tick(tick(0.0, Signal.STOP), now=0.0, now_wall=T0)
    assert fleet.faults() == {}
    items, _ = fleet.tick(tick(3.0, Signal.STOP), now=3.0, now_wall=T0)
    assert RID in fleet.faults()
    assert fleet.stops_refused == 1
    reports = [i.report for i in items if isinstance(i, Arrival)]
    assert reports
    assert all(r.stop_refused for r in reports)


def test_a_standing_robot_is_restamped_on_ticks_a_driving_one_is_not() -> None:
    fleet = Vda5050Fleet(Vda5050Config())
    fleet.receive(f"{TOPIC}/state", standing(), received=10.0)
    later = 10.0 + REFRESH_EVERY
    items, _ = fleet.tick(tick(later, Signal.GO), now=later, now_wall=T0)
    (item,) = items
    assert isinstance(item, Arrival)
    assert item.report.stamp == later
    assert fleet.tick(tick(later + 0.1, Signal.GO), now=later + 0.1, now_wall=T0)[0] == []
    driving = Vda5050Fleet(Vda5050Config())
    driving.receive(f"{TOPIC}/state", encoded(), received=10.0)
    assert driving.tick(tick(later, Signal.GO), now=later, now_wall=T0)[0] == []


def test_the_final_tick_pauses_every_robot_and_reposts_nothing() -> None:
    fleet = Vda5050Fleet(Vda5050Config())
    fleet.receive(f"{TOPIC}/state", standing(), received=0.0)
    items, (out,) = fleet.tick(tick(5.0, Signal.STOP, final=True), now=5.0, now_wall=T0)
    assert items == []
    assert out.message["actions"][0]["actionType"] == "startPause"
