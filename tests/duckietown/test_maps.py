"""Map parsing, the lane graph and the intersection zones of Duckietown maps."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest
import yaml

from fleetlight.duckietown.maps import (
    DEFAULT_TILE_SIZE,
    Heading,
    MapError,
    TileKind,
    Turn,
    example_map,
    example_maps,
    load_town,
    parse_town,
)

# straights, curves, 3-ways and a 4-way: a ring with a cross road (row 0 is north)
SMALL = """
tiles:
- [floor, floor       , floor     , floor      , floor     , floor       , floor]
- [floor, curve_left/W, straight/W, 3way_left/W, straight/W, curve_left/N, floor]
- [floor, straight/S  , grass     , straight/N , grass     , straight/N  , floor]
- [floor, 3way_left/S , straight/E, 4way       , straight/E, 3way_left/N , floor]
- [floor, straight/S  , asphalt   , straight/S , grass     , straight/N  , floor]
- [floor, curve_left/S, straight/E, 3way_left/E, straight/E, curve_left/E, floor]
- [floor, floor       , floor     , floor      , floor     , floor       , floor]
objects:
- kind: duckie
  pos: [1.5, 1.5]
tile_size: 0.6
"""

# left and right curves
EIGHT = """
tiles:
- [floor, floor       , floor       , floor        , floor     , floor        , floor]
- [floor, curve_left/W, straight/W  , curve_left/N , floor     , floor        , floor]
- [floor, straight/S  , grass       , straight/N   , floor     , floor        , floor]
- [floor, curve_left/S, straight/E  , 4way         , straight/E, curve_right/E, floor]
- [floor, floor       , floor       , straight/S   , grass     , straight/N   , floor]
- [floor, floor       , floor       , curve_right/W, straight/W, curve_right/S, floor]
- [floor, floor       , floor       , floor        , floor     , floor        , floor]
"""


def small() -> dict[str, object]:
    return yaml.safe_load(SMALL)  # type: ignore[no-any-return]


def test_small_town_parses_tiles_kinds_and_orientations() -> None:
    town = parse_town(small())
    assert town.shape == (7, 7)
    assert town.tile_size == 0.6
    t = town.tiles[1][3]
    assert t.kind is TileKind.THREEWAY_LEFT
    assert t.orientation is Heading.W
    assert t.sides == {Heading.E, Heading.W, Heading.S}
    assert town.tiles[3][3].kind is TileKind.FOURWAY
    assert town.tiles[3][3].sides == set(Heading)


def test_curve_left_connects_the_entry_side_and_the_left_side() -> None:
    town = parse_town(small())
    # curve_left/W: driving west onto it (through its east side), it turns left (south)
    assert town.tiles[1][1].sides == {Heading.E, Heading.S}
    # curve_right/E: driving east onto it (through its west side), it turns right (south)
    eight = parse_town(yaml.safe_load(EIGHT))
    assert eight.tiles[3][5].sides == {Heading.W, Heading.S}
    assert eight.tiles[3][5].kind is TileKind.CURVE_RIGHT
    assert nx.is_strongly_connected(eight.graph)


def test_row_zero_is_north_and_y_grows_northwards() -> None:
    town = parse_town(small())
    assert town.tile_origin(6, 0) == (0.0, 0.0)
    assert town.tile_origin(0, 0) == (0.0, pytest.approx(3.6))
    assert town.tile_at(0.1, 3.7) == (0, 0)
    assert town.size == (pytest.approx(4.2), pytest.approx(4.2))


def test_default_tile_size_and_ignored_keys() -> None:
    data = small()
    del data["tile_size"]
    data["start_tile"] = [1, 1]
    assert parse_town(data).tile_size == DEFAULT_TILE_SIZE


def test_lane_graph_is_strongly_connected_on_a_connected_map() -> None:
    g = parse_town(small()).graph
    assert nx.is_strongly_connected(g)


def test_lanes_join_end_to_start_and_keep_right() -> None:
    town = parse_town(small())
    for lane in town.lanes:
        for nxt in town.graph.successors(lane.end):
            following = town.lane(lane.end, nxt)
            assert np.allclose(lane.points[-1], following.points[0], atol=1e-9)
        # keep right: the lane's centreline is lane_offset to the right of the tile's middle
        r, c = lane.tile
        x0, y0 = town.tile_origin(r, c)
        centre = np.array([x0 + town.tile_size / 2, y0 + town.tile_size / 2])
        h = np.array(lane.heading_in.vector, dtype=float)
        right = np.array(lane.heading_in.right.vector, dtype=float)
        assert np.dot(lane.points[0] - centre, right) == pytest.approx(town.lane_offset)
        assert np.dot(lane.points[0] - centre, h) == pytest.approx(-town.tile_size / 2)


def test_turns_and_lengths_in_a_four_way() -> None:
    town = parse_town(small())
    lanes = [ln for ln in town.lanes if ln.tile == (3, 3)]
    assert len(lanes) == 12
    s, off = town.tile_size, town.lane_offset
    for ln in lanes:
        if ln.turn is Turn.STRAIGHT:
            assert ln.length == pytest.approx(s)
        elif ln.turn is Turn.LEFT:
            assert ln.length == pytest.approx((s / 2 + off) * math.pi / 2, rel=1e-3)
        else:
            assert ln.length == pytest.approx((s / 2 - off) * math.pi / 2, rel=1e-3)


def test_one_zone_per_intersection_tile_with_approach_areas() -> None:
    town = parse_town(small())
    assert sorted(str(z.zone_id) for z in town.zones) == ["r1c3", "r3c1", "r3c3", "r3c5", "r5c3"]
    z = next(z for z in town.zones if z.zone_id == "r3c3")
    x0, y0 = town.tile_origin(3, 3)
    s = town.tile_size
    inside, near = z.contains(np.array([[x0 + s / 2, y0 + s / 2]]))
    assert inside[0]
    assert near[0]
    # a robot at the stop line on the incoming lane of the south side: queued, not inside
    stop = np.array([[x0 + s / 2 + town.lane_offset, y0 - town.stop_distance]])
    inside, near = z.contains(stop)
    assert near[0]
    assert not inside[0]
    # the outgoing lane on that side is not an approach
    out = np.array([[x0 + s / 2 - town.lane_offset, y0 - town.stop_distance]])
    assert not z.contains(out)[1][0]


def test_disjoint_movements_may_be_declared_compatible() -> None:
    town = parse_town(small(), compatible="disjoint")
    z = next(z for z in town.zones if z.zone_id == "r3c3")
    assert z.compatible_with("east:straight", "west:straight")
    assert not z.compatible_with("south:left", "north:straight")
    plain = next(z for z in parse_town(small()).zones if z.zone_id == "r3c3")
    assert not plain.compatible_with("east:straight", "west:straight")


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ((2, 3, "floor"), r"tile \(row 1, col 3\) '3way_left/W'.*south side"),
        ((1, 4, "straight/N"), r"tile \(row 1, col 3\) '3way_left/W'.*east side"),
        ((3, 3, "6way"), r"tile \(row 3, col 3\) '6way': unknown tile kind"),
        ((3, 4, "curve_right/Q"), r"tile \(row 3, col 4\).*orientation"),
        ((5, 5, "curve_right/E"), r"tile \(row 4, col 5\) 'straight/N'.*south side"),
        ((2, 1, "straight"), r"tile \(row 2, col 1\).*needs an orientation"),
    ],
)
def test_broken_maps_are_refused_naming_the_tile(
    change: tuple[int, int, str], message: str
) -> None:
    data = small()
    r, c, text = change
    data["tiles"][r][c] = text  # type: ignore[index]
    with pytest.raises(MapError, match=message):
        parse_town(data)


def test_a_road_off_the_map_edge_is_refused() -> None:
    with pytest.raises(MapError, match=r"row 0, col 0.*runs off the map on the west side"):
        parse_town({"tiles": [["straight/E", "straight/E"]]})


@pytest.mark.parametrize(
    "data",
    [{}, {"tiles": []}, {"tiles": [["floor"], ["floor", "floor"]]}, {"tiles": [["floor"]]}],
)
def test_malformed_maps_are_refused(data: dict[str, object]) -> None:
    with pytest.raises(MapError):
        parse_town(data)


def test_bad_tile_size_is_refused() -> None:
    data = small()
    data["tile_size"] = -1
    with pytest.raises(MapError, match="tile_size"):
        parse_town(data)


@pytest.mark.parametrize("name", example_maps())
def test_shipped_maps_load_and_connect(name: str) -> None:
    town = load_town(example_map(name))
    assert nx.is_strongly_connected(town.graph)
    assert town.zones


def test_shipped_small_town_has_every_tile_kind_the_demo_needs() -> None:
    town = load_town(example_map("small_town"))
    kinds = {t.kind for t in town.road_tiles()}
    assert {
        TileKind.STRAIGHT,
        TileKind.CURVE_LEFT,
        TileKind.THREEWAY_LEFT,
        TileKind.FOURWAY,
    } <= kinds
    assert town.size == (pytest.approx(4.095), pytest.approx(4.095))


def test_load_town_names_the_file(tmp_path: object) -> None:
    from pathlib import Path

    p = Path(str(tmp_path)) / "broken.yaml"
    p.write_text("tiles:\n- [straight/N]\n")
    with pytest.raises(MapError, match=r"broken.yaml: tile \(row 0, col 0\)"):
        load_town(p)
