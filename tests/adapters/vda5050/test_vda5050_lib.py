"""``fleetlight serve --vda5050`` against a third-party stack: vda-5050-lib 1.4.0 (npm,
pinned in ``node/package.json``, installed by ``.ci/run`` with ``npm ci``), its AGVs
(``AgvController`` with the ``VirtualAgvAdapter``) and its master control
(``MasterController`` giving the orders), speaking VDA 5050 2.0.0 on a real mosquitto.

fleetlight runs as the integrator runs it: ``[vda5050] version = "2.0.0"`` and
``compat = "vda-5050-lib"``, one ``serve`` process for the module; each test's fleet has
its own manufacturer and map, so that the AGVs of one test (held as occupants where they
went offline) never meet another's. The AGVs' own reports judge the outcome: who paused (their
``paused``), that a paused AGV stands still, the distance between their centres (0.5 m
discs: 1 m or more means no overlap), that every order reached its last node, and that
no AGV ever carried an error.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from .conftest import MOSQUITTO, Broker, free_port, wait_until
from .thirdparty import Serve, fleet_process, lines, read_events, require_vda5050_lib, run_fleet

pytestmark = pytest.mark.network

RADIUS = 0.5  # fleetlight's default footprint for AGVs without a factsheet


@dataclass
class Site:
    """The module's broker and ``serve``; ``fleet()`` names a fresh fleet on it."""

    broker: Broker
    serve: Serve
    _n: Iterator[int]

    def fleet(self) -> tuple[str, int]:
        """A fresh manufacturer (its map is named alike) and the log's current line."""
        return f"lib{next(self._n)}", self.serve.mark()


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Site]:
    require_vda5050_lib()
    if MOSQUITTO is None:
        pytest.skip("mosquitto is not installed (Debian: apt-get install mosquitto)")
    d = tmp_path_factory.mktemp("vda5050-lib")
    broker = Broker(directory=d, port=free_port())
    broker.start()
    try:
        with Serve(broker.url, _config(d)) as serve:
            yield Site(broker=broker, serve=serve, _n=itertools.count(1))
    finally:
        broker.stop()


SPEED = 2.0
"""The AGVs' speed (m/s). vda-5050-lib's AGVs have no factsheet (2.0 sends one on
request only, and the library's is empty), so fleetlight is told their top speed."""


def _config(tmp_path: Path, **vda: Any) -> Path:
    table = {"version": "2.0.0", "compat": "vda-5050-lib", "max_speed": SPEED, **vda}
    body = "\n".join(
        f"{k} = {str(v).lower() if isinstance(v, bool) else repr(v)}" for k, v in table.items()
    )
    path = tmp_path / "fleetlight.toml"
    path.write_text(f"[vda5050]\n{body}\n".replace("'", '"'))
    return path


def _spec(site: Site, maker: str, agvs: list[dict[str, Any]], **over: Any) -> dict[str, Any]:
    spec: dict[str, Any] = {
        "broker": site.broker.url,
        "interfaceName": "uagv",
        "vdaVersion": "2.0.0",
        "manufacturer": maker,
        "mapId": maker,
        "tickRate": 20,
        "sampleMs": 50,
        "startAfterMs": 1000,
        "timeoutMs": 30000,
        "agvs": agvs,
    }
    spec.update(over)
    return spec


CROSSING = [
    {"serial": "a1", "route": [[-5.0, 0.0], [5.0, 0.0]], "speed": SPEED},
    {"serial": "a2", "route": [[0.0, -5.0], [0.0, 5.0]], "speed": SPEED},
]
"""Two AGVs crossing at (0, 0) with equal arrival."""


def _all_reached_their_last_node(run: Any, agvs: list[dict[str, Any]]) -> None:
    assert run.end == "done", run.events[-5:]
    for a in agvs:
        (done,) = run.of("done", a["serial"])
        assert not done["withError"]
        assert done["lastNodeId"] == f"{a['serial']}-n{len(a['route']) - 1}"


def _crossing_holds_exactly_one(run: Any) -> str:
    paused = run.paused_agvs()
    assert len(paused) == 1, paused
    (held,) = paused
    assert run.moved_while_paused(held) < 1e-6  # it really stands
    assert not run.pos[held][-1]["paused"]  # released
    assert run.min_distance("a1", "a2") >= 2 * RADIUS
    return str(held)


def test_crossing_one_agv_is_paused_stands_and_both_orders_finish(site: Site) -> None:
    maker, since = site.fleet()
    run = run_fleet(_spec(site, maker, CROSSING))
    _all_reached_their_last_node(run, CROSSING)
    held = _crossing_holds_exactly_one(run)
    # the pause landed and was lifted, both FINISHED by the AGV itself
    assert ("startPause", "FINISHED") in run.pause_actions(held)
    assert ("stopPause", "FINISHED") in run.pause_actions(held)
    assert run.errors_seen() == []
    assert "STOP REFUSED" not in site.serve.log(since)


def test_states_every_30_s_and_visualization_at_10_hz_do_not_flap(site: Site) -> None:
    # the AGVs stand for 3 s (more than the coordinator's stale_after) before their
    # orders: a state only on events and every 30 s must not make them stale, and while
    # they drive their positions come from visualization
    maker, since = site.fleet()
    spec = _spec(
        site,
        maker,
        CROSSING,
        publishStateInterval=30000,
        publishVisualizationInterval=100,
        startAfterMs=3000,
    )
    run = run_fleet(spec)
    _all_reached_their_last_node(run, CROSSING)
    held = _crossing_holds_exactly_one(run)
    starts = [a for a in run.pause_actions(held) if a[0] == "startPause"]
    assert len(starts) == 1, run.pause_actions(held)  # one pause, no pause/resume flapping
    other = ({"a1", "a2"} - {held}).pop()
    assert run.pause_actions(other) == []
    assert run.errors_seen() == []
    assert "STOP REFUSED" not in site.serve.log(since)


def test_standing_agvs_with_a_state_every_30_s_and_no_visualization_are_not_stale(
    site: Site,
) -> None:
    # nothing but the state on start-up for 4 s (twice the coordinator's stale_after):
    # standing AGVs (driving false) are where their last state says until it changes
    maker, since = site.fleet()
    spec = _spec(
        site,
        maker,
        CROSSING,
        orders=False,
        publishStateInterval=30000,
        publishVisualizationInterval=0,
        timeoutMs=4000,
        sampleMs=200,
    )
    run = run_fleet(spec)
    assert run.end == "timeout"
    assert run.paused_agvs() == set()
    assert run.pause_actions("a1") == run.pause_actions("a2") == []
    assert run.errors_seen() == []
    assert "STOP REFUSED" not in site.serve.log(since)


FOUR = [
    {"serial": "a1", "route": [[-6.0, -0.8], [6.0, -0.8]], "speed": SPEED},
    {"serial": "a2", "route": [[0.8, -6.0], [0.8, 6.0]], "speed": SPEED},
    {"serial": "a3", "route": [[6.0, 0.8], [-6.0, 0.8]], "speed": SPEED},
    {"serial": "a4", "route": [[-0.8, 6.0], [-0.8, -6.0]], "speed": SPEED},
]
"""Four AGVs from four sides at equal arrival, on lanes 1.6 m apart (right-hand traffic):
a square of four crossings, each AGV through two of them. (At 1.2 m, with 1 m AGVs, the
precedence policy's clearance of a quarter diameter makes the two opposite lanes one
long head-on conflict, which only a replan undoes, and vda-5050-lib takes no replan
action: serve's default policy then holds all four.)"""


def test_four_agvs_through_four_crossings(site: Site) -> None:
    maker, _ = site.fleet()
    run = run_fleet(_spec(site, maker, FOUR, timeoutMs=45000), timeout=70.0)
    _all_reached_their_last_node(run, FOUR)
    names = [a["serial"] for a in FOUR]
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            assert run.min_distance(a, b) >= 2 * RADIUS, (a, b)
    assert run.paused_agvs(), "nobody was held at any crossing"
    for a in run.paused_agvs():
        assert run.moved_while_paused(a) < 1e-6
        assert not run.pos[a][-1]["paused"]
    # steady signals (issue 19): at most one pause per AGV in the whole crossing
    pauses = {
        a: len({aid for kind, aid in run.pause_action_ids(a) if kind == "startPause"})
        for a in names
    }
    assert max(pauses.values()) <= 1, pauses
    assert run.errors_seen() == []


def test_agv_that_refuses_its_pause_has_its_partner_held(site: Site) -> None:
    # a2 is the one fleetlight pauses at this crossing (ties go by id), and its safety
    # controller vetoes every startPause: the library reports it in the AGV's errors
    maker, since = site.fleet()
    agvs = [dict(CROSSING[0]), dict(CROSSING[1], refusePause=True)]
    run = run_fleet(_spec(site, maker, agvs))
    log = site.serve.log(since)
    assert f"STOP REFUSED by robot {maker}/a2" in log, log
    assert f"STOP REFUSED by robot {maker}/a1" not in log
    assert run.min_distance("a1", "a2") >= 2 * RADIUS
    assert "a2" not in run.paused_agvs()
    assert "a1" in run.paused_agvs()  # held instead
    assert run.moved_while_paused("a1") < 1e-6
    _all_reached_their_last_node(run, agvs)
    refused = [e for e in run.errors_seen() if "vetoed" in e.get("errorDescription", "")]
    assert refused, run.errors_seen()
    # the only errors are the veto's: none caused by the form of fleetlight's messages
    assert all("vetoed" in e.get("errorDescription", "") for e in run.errors_seen())


def test_dropped_link_leaves_the_agv_an_occupant_at_its_last_position(site: Site) -> None:
    # a2 stands on a1's way (no order); its process dies (SIGKILL): the broker sends its
    # last will CONNECTIONBROKEN, and a1 must still stop short of where a2 stood
    maker, since = site.fleet()
    serve = site.serve
    doomed = _spec(
        site,
        maker,
        [{"serial": "a2", "route": [[0.0, 0.0], [0.0, 1.0]]}],
        master=False,
        timeoutMs=60000,
        sampleMs=100,
    )
    proc = fleet_process(doomed)
    stream = lines(proc)
    assert next(e for e in stream if e["ev"] == "ready")
    last = next(e for e in stream if e["ev"] == "pos")
    assert wait_until(lambda: f"{maker}/a2: connection ONLINE" in serve.log(since), 10.0)
    proc.kill()
    proc.wait(timeout=10)
    assert proc.stdout is not None
    proc.stdout.close()
    assert wait_until(lambda: f"{maker}/a2: connection CONNECTIONBROKEN" in serve.log(since), 10.0)
    run = run_fleet(_spec(site, maker, [CROSSING[0]], timeoutMs=8000))
    assert "CONNECTIONBROKEN: held as an occupant" in serve.log(since)
    assert run.end == "timeout"  # a1 waits before the dead AGV
    assert run.min_distance_to("a1", (last["x"], last["y"])) >= 2 * RADIUS
    assert run.pos["a1"][-1]["paused"]
    assert run.errors_seen() == []


def test_malformed_input_holds_its_agv_names_it_and_the_fleet_carries_on(site: Site) -> None:
    from .netkit import Probe

    maker, since = site.fleet()
    serve = site.serve
    intruder = Probe(site.broker.port)
    proc = fleet_process(_spec(site, maker, CROSSING, startAfterMs=2500))
    stream = lines(proc)
    assert next(e for e in stream if e["ev"] == "ready")
    # broken JSON for a1, and a state missing nearly everything for a stranger
    intruder.pub(f"uagv/v2/{maker}/a1/state", b"{not json")
    intruder.pub(f"uagv/v2/{maker}/a9/state", {"headerId": 1, "version": "2.0.0"})
    assert wait_until(lambda: f"{maker}/a1': (message): broken JSON" in serve.log(since), 10.0)
    assert wait_until(
        lambda: f"{maker}/a9': actionStates: state: actionStates: missing" in serve.log(since),
        10.0,
    )
    run = read_events(proc, 60.0)
    intruder.close()
    _all_reached_their_last_node(run, CROSSING)
    assert run.min_distance("a1", "a2") >= 2 * RADIUS
    assert run.errors_seen() == []
