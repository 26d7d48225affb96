"""Pure conversions: states in, messages out (no network)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fleetlight.adapters.vda5050.messages import (
    Footprint,
    footprint_from_factsheet,
    iso_timestamp,
    parse_timestamp,
    report_from_state,
    state_from_json,
)
from fleetlight.adapters.vda5050.nurbs import NurbsError, clamped_uniform_knots, nurbs_points
from fleetlight.adapters.vda5050.robot_messages import factsheet_to_json, state_to_json
from fleetlight.adapters.vda5050.topics import Release, Version
from fleetlight.core.types import InvalidReport

from .states import T0, iso, state, v2_factsheet, v2_state

KW = {"manufacturer": "KIT", "serial_number": "0001", "received": 100.0}


def test_timestamps_are_iso_utc_with_milliseconds() -> None:
    assert iso_timestamp(T0 + 0.1234) == "2027-01-15T08:00:00.123Z"
    assert parse_timestamp("2027-01-15T08:00:00.123Z") == pytest.approx(T0 + 0.123)
    assert parse_timestamp("2027-01-15T09:00:00.123+01:00") == pytest.approx(T0 + 0.123)


def test_state_without_path_is_a_report_without_path() -> None:
    r = report_from_state(state(), **KW)
    assert r.robot_id == "KIT/0001"
    assert r.position == (1.0, 2.0)
    assert r.heading == 0.5
    assert r.speed == pytest.approx(0.5)  # |(0.3, 0.4)|
    assert (r.radius, r.max_speed) == (0.5, 1.0)  # the defaults without a factsheet
    assert r.path is None
    assert r.stamp == 100.0


def test_intermediate_path_etas_become_path_times_on_the_loop_clock() -> None:
    poly = [{"x": 3.0, "y": 2.0, "eta": iso(T0 + 2)}, {"x": 3.0, "y": 6.0, "eta": iso(T0 + 6)}]
    r = report_from_state(state(intermediatePath={"polyline": poly}), **KW)
    assert r.path is not None
    assert r.path_times is not None
    assert r.path.tolist() == [[1.0, 2.0], [3.0, 2.0], [3.0, 6.0]]
    assert r.path_times.tolist() == [100.0, 102.0, 106.0]


def test_etas_going_backwards_are_refused_naming_the_point() -> None:
    poly = [{"x": 3.0, "y": 2.0, "eta": iso(T0 + 5)}, {"x": 3.0, "y": 6.0, "eta": iso(T0 + 1)}]
    with pytest.raises(InvalidReport) as e:
        report_from_state(state(intermediatePath={"polyline": poly}), **KW)
    assert e.value.field == "intermediatePath.polyline[1].eta"
    assert e.value.robot_id == "KIT/0001"


def test_planned_path_nurbs_is_evaluated_with_weights() -> None:
    # a quarter circle of radius 2 around (1, 0): an exact rational quadratic
    cps = [{"x": 3.0, "y": 0.0}, {"x": 3.0, "y": 2.0, "weight": 2**-0.5}, {"x": 1.0, "y": 2.0}]
    traj = {"degree": 2, "knotVector": [0, 0, 0, 1, 1, 1], "controlPoints": cps}
    r = report_from_state(state(plannedPath={"trajectory": traj}), **KW)
    assert r.path is not None
    d = np.hypot(r.path[:, 0] - 1.0, r.path[:, 1])
    assert np.allclose(d, 2.0)
    assert r.path[0].tolist() == pytest.approx([3.0, 0.0])
    assert r.path[-1].tolist() == pytest.approx([1.0, 2.0])
    assert r.path_times is None


def test_nurbs_default_knots_are_clamped_uniform() -> None:
    assert clamped_uniform_knots(4, 2).tolist() == [0, 0, 0, 0.5, 1, 1, 1]
    pts = nurbs_points([(0, 0), (1, 1), (2, 0), (3, 1)], degree=2)
    assert pts[0].tolist() == [0, 0]
    assert pts[-1].tolist() == pytest.approx([3, 1])


def test_nurbs_degree_one_is_its_control_polygon() -> None:
    assert nurbs_points([(0, 0), (1, 0), (1, 1)]).tolist() == [[0, 0], [1, 0], [1, 1]]


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"degree": 3}, "controlPoints"),
        ({"degree": 2, "knots": [0, 0, 1, 1]}, "knotVector"),
        ({"degree": 2, "knots": [0, 0, 0, 0, 0, 0]}, "knotVector"),
        ({"degree": 2, "weights": [1, 0, 1]}, "controlPoints.weight"),
    ],
)
def test_inconsistent_nurbs_is_refused_naming_the_part(kwargs: dict, field: str) -> None:
    with pytest.raises(NurbsError) as e:
        nurbs_points([(0, 0), (1, 1), (2, 0)], **kwargs)
    assert e.value.field == field


def test_bad_knot_vector_in_a_state_names_the_state_field() -> None:
    traj = {"degree": 2, "knotVector": [0, 0, 1], "controlPoints": [{"x": 0, "y": 0}] * 3}
    with pytest.raises(InvalidReport) as e:
        report_from_state(state(plannedPath={"trajectory": traj}), **KW)
    assert e.value.field == "plannedPath.trajectory.knotVector"


def test_released_order_nodes_are_the_path_when_nothing_better() -> None:
    nodes = [
        {
            "nodeId": "b",
            "sequenceId": 4,
            "released": True,
            "nodePosition": {"x": 5.0, "y": 5.0, "mapId": "hall"},
        },
        {
            "nodeId": "a",
            "sequenceId": 2,
            "released": True,
            "nodePosition": {"x": 5.0, "y": 2.0, "mapId": "hall"},
        },
        {
            "nodeId": "c",
            "sequenceId": 6,
            "released": False,
            "nodePosition": {"x": 9.0, "y": 9.0, "mapId": "hall"},
        },
        {
            "nodeId": "d",
            "sequenceId": 8,
            "released": True,
            "nodePosition": {"x": 9.0, "y": 9.0, "mapId": "other-floor"},
        },
    ]
    r = report_from_state(state(nodeStates=nodes), **KW)
    assert r.path is not None
    assert r.path.tolist() == [[1, 2], [5, 2], [5, 5]]


def test_intermediate_path_wins_over_planned_path() -> None:
    poly = [{"x": 3.0, "y": 2.0, "eta": iso(T0 + 2)}]
    traj = {"controlPoints": [{"x": 0, "y": 0}, {"x": 9, "y": 9}]}
    r = report_from_state(
        state(intermediatePath={"polyline": poly}, plannedPath={"trajectory": traj}), **KW
    )
    assert r.path is not None
    assert r.path.tolist() == [[1, 2], [3, 2]]


def test_footprint_is_used_for_radius_speed_and_braking() -> None:
    fp = Footprint(radius=0.8, max_speed=2.0, max_decel=1.5)
    r = report_from_state(state(), **KW, footprint=fp)
    assert (r.radius, r.max_speed, r.max_decel) == (0.8, 2.0, 1.5)


def test_factsheet_gives_the_disc_around_the_rectangle() -> None:
    f = factsheet_to_json(
        header_id=0,
        timestamp=T0,
        manufacturer="KIT",
        serial_number="0001",
        width=0.6,
        length=0.8,
        max_speed=1.2,
        max_accel=0.5,
        max_decel=0.7,
    )
    fp = footprint_from_factsheet(f)
    assert fp.radius == pytest.approx(0.5)
    assert (fp.max_speed, fp.max_decel) == (1.2, 0.7)


def test_offset_shifts_the_map_frame() -> None:
    poly = [{"x": 3.0, "y": 2.0, "eta": iso(T0 + 2)}]
    r = report_from_state(state(intermediatePath={"polyline": poly}), **KW, offset=(1e6, 0.0))
    assert r.position == (1e6 + 1.0, 2.0)
    assert r.path is not None
    assert r.path[1].tolist() == [1e6 + 3.0, 2.0]


@pytest.mark.parametrize(
    ("over", "field"),
    [
        ({"serialNumber": "0002"}, "serialNumber"),
        ({"manufacturer": "ACME"}, "manufacturer"),
        (
            {"mobileRobotPosition": {"x": 1, "y": 2, "theta": 0, "mapId": "m", "localized": False}},
            "mobileRobotPosition.localized",
        ),
        (
            {
                "mobileRobotPosition": {
                    "x": "1",
                    "y": 2,
                    "theta": 0,
                    "mapId": "m",
                    "localized": True,
                }
            },
            "mobileRobotPosition.x",
        ),
        ({"timestamp": "yesterday"}, "timestamp"),
        ({"driving": "yes"}, "driving"),
    ],
)
def test_bad_states_are_refused_naming_robot_and_field(over: dict, field: str) -> None:
    with pytest.raises(InvalidReport) as e:
        report_from_state(state(**over), **KW)
    assert e.value.robot_id == "KIT/0001"
    assert e.value.field == field


def test_missing_required_field_is_named() -> None:
    msg = state()
    del msg["safetyState"]
    with pytest.raises(InvalidReport) as e:
        report_from_state(msg, **KW)
    assert e.value.field == "safetyState"


def test_missing_position_is_refused() -> None:
    msg = state()
    del msg["mobileRobotPosition"]
    with pytest.raises(InvalidReport) as e:
        report_from_state(msg, **KW)
    assert e.value.field == "mobileRobotPosition"


def test_state_info_carries_pause_zone_requests_and_action_states() -> None:
    zr = [
        {
            "requestId": "q1",
            "requestType": "ACCESS",
            "zoneId": "X",
            "zoneSetId": "S",
            "requestStatus": "REQUESTED",
        }
    ]
    ias = [{"actionId": "p1", "actionType": "startPause", "actionStatus": "FINISHED"}]
    info = state_from_json(state(paused=True, zoneRequests=zr, instantActionStates=ias), **KW)
    assert info.paused is True
    assert info.action_states == {"p1": "FINISHED"}
    assert [(z.request_id, z.zone_id, z.status) for z in info.zone_requests] == [
        ("q1", "X", "REQUESTED")
    ]
    assert info.map_id == "hall"
    assert info.timestamp == pytest.approx(T0)


def test_v2_state_reads_agv_position_and_order_nodes() -> None:
    info = state_from_json(v2_state(), **KW, version=Version.V2)
    r = info.report
    assert r.position == (1.0, 2.0)
    assert r.speed == 0.5
    assert r.path is not None
    assert r.path.tolist() == [[1, 2], [5, 2], [5, 5]]
    assert info.action_states == {"a1": "FINISHED"}


def test_v2_state_is_refused_in_v3_mode() -> None:
    with pytest.raises(InvalidReport) as e:
        report_from_state(v2_state(), **KW)
    assert e.value.field in {"instantActionStates", "powerSupply"}


def test_v2_unlocalized_robot_is_refused() -> None:
    pos = {"x": 1.0, "y": 2.0, "theta": 0.0, "mapId": "hall", "positionInitialized": False}
    with pytest.raises(InvalidReport) as e:
        report_from_state(v2_state(agvPosition=pos), **KW, version=Version.V2)
    assert e.value.field == "mobileRobotPosition.localized"


def test_simulated_agv_state_round_trips() -> None:
    msg = state_to_json(
        header_id=1,
        timestamp=T0,
        manufacturer="KIT",
        serial_number="0001",
        position=(1.0, 2.0),
        theta=4.0,
        map_id="hall",
        velocity=(0.5, 0.0, 0.1),
        path=[(2.0, 2.0), (2.0, 4.0)],
        etas=[T0 + 1, T0 + 3],
        paused=True,
        driving=False,
    )
    info = state_from_json(msg, **KW)
    assert info.paused is True
    assert info.report.heading == pytest.approx(4.0 - 2 * math.pi)
    assert info.report.path_times is not None
    assert info.report.path_times.tolist() == [100.0, 101.0, 103.0]


@pytest.mark.parametrize("release", [Release.V2_0, Release.V2_1])
def test_v2_factsheet_names_its_speeds_differently(release: Release) -> None:
    fp = footprint_from_factsheet(v2_factsheet(release.value), version=release)
    assert (fp.radius, fp.max_speed, fp.max_decel) == (pytest.approx(0.5), 2.0, 1.0)
    assert fp.state_interval == 30.0


def test_v2_factsheet_is_checked_against_its_release() -> None:
    msg = v2_factsheet()
    del msg["physicalParameters"]["speedMax"]
    with pytest.raises(ValueError, match=r"physicalParameters\.speedMax"):
        footprint_from_factsheet(msg, version=Release.V2_1)
    with pytest.raises(ValueError, match="factsheet: "):
        footprint_from_factsheet(v2_factsheet(), version=Release.V3_0)
