"""Map files users already have: ROS map_server YAML + PGM/PNG, MovingAI, text and images."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from scipy import ndimage

from fleetlight.sim.config import RobotConfig
from fleetlight.sim.maps import (
    BUILTIN_MAPS,
    MapError,
    builtin_map,
    load_map,
    read_map,
    robot_in_cells,
    scale_grid,
)

# grey levels: 254 free, 0 occupied, 128 between the thresholds (unknown)
FREE, OCC, UNKNOWN = 254, 0, 128

MOVINGAI = """type octile
height 3
width 4
map
@..T
.GSW
O...
"""


def write_ros(
    tmp_path: Path, pixels: list[list[int]], *, suffix: str = ".pgm", extra: str = ""
) -> Path:
    img = tmp_path / f"room{suffix}"
    Image.fromarray(np.array(pixels, dtype=np.uint8), mode="L").save(img)
    yml = tmp_path / "room.yaml"
    yml.write_text(
        f"image: {img.name}\nresolution: 0.05\norigin: [-1.0, 2.0, 0.0]\n"
        f"negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.25\n{extra}"
    )
    return yml


def test_ros_map_reads_occupied_free_and_unknown_bottom_row_first(tmp_path: Path) -> None:
    yml = write_ros(tmp_path, [[OCC, FREE, UNKNOWN], [FREE, FREE, FREE]])
    info = read_map(yml)
    # the image's top row is the world's highest row; unknown counts as occupied
    assert info.world.occupied.tolist() == [[False, False, False], [True, False, True]]
    assert info.resolution == 0.05
    assert info.origin == (-1.0, 2.0, 0.0)
    assert info.world.name == "room"


def test_ros_map_from_png_with_negate(tmp_path: Path) -> None:
    yml = write_ros(tmp_path, [[255, 0]], suffix=".png")
    yml.write_text(yml.read_text().replace("negate: 0", "negate: 1"))
    assert load_map(yml).occupied.tolist() == [[True, False]]


def test_ros_map_transparent_pixels_are_unknown(tmp_path: Path) -> None:
    rgba = np.full((1, 2, 4), 255, dtype=np.uint8)
    rgba[0, 1, 3] = 0
    Image.fromarray(rgba, mode="RGBA").save(tmp_path / "a.png")
    yml = tmp_path / "a.yaml"
    yml.write_text("image: a.png\nresolution: 0.1\norigin: [0, 0, 0]\n")
    assert load_map(yml).occupied.tolist() == [[False, True]]


def test_cell_size_scales_every_cell_to_a_block_and_the_resolution(tmp_path: Path) -> None:
    yml = write_ros(tmp_path, [[OCC, FREE]])
    info = read_map(yml, cell_size=3)
    assert info.world.occupied.shape == (3, 6)
    assert info.world.occupied[:, :3].all()
    assert not info.world.occupied[:, 3:].any()
    assert info.resolution == pytest.approx(0.05 / 3)


def test_scale_grid_rejects_a_zero_cell_size() -> None:
    with pytest.raises(ValueError, match="cell size"):
        scale_grid(np.zeros((1, 1), dtype=np.bool_), 0)


def test_movingai_map_free_and_blocked_characters(tmp_path: Path) -> None:
    p = tmp_path / "tiny.map"
    p.write_text(MOVINGAI)
    occ = load_map(p).occupied[::-1]  # top row first, as in the file
    assert occ.astype(int).tolist() == [[1, 0, 0, 1], [0, 0, 0, 1], [1, 0, 0, 0]]


def test_movingai_map_with_a_cell_size(tmp_path: Path) -> None:
    p = tmp_path / "tiny.map"
    p.write_text(MOVINGAI)
    w = load_map(p, cell_size=6)
    assert (w.width, w.height) == (24, 18)
    assert w.occupied[12:18, 0:6].all()  # '@' at the top-left is a 6 x 6 block


def test_text_and_image_maps_still_load(tmp_path: Path) -> None:
    t = tmp_path / "t.txt"
    t.write_text("#.\n..\n")
    assert load_map(t).occupied.tolist() == [[False, False], [True, False]]
    img = tmp_path / "i.png"
    Image.fromarray(np.array([[0, 255]], dtype=np.uint8)).save(img)
    assert load_map(img).occupied.tolist() == [[True, False]]


@pytest.mark.parametrize(
    ("text", "where"),
    [
        (MOVINGAI.replace("@..T", "@.xT"), "line 5, column 3: unknown map character 'x'"),
        (MOVINGAI.replace("O...", "O.."), "line 7, column 4: ragged row"),
        (MOVINGAI.replace("height 3", "height 4"), "line 5: MovingAI map is 4 x 3 cells"),
        (MOVINGAI.replace("width 4", "width four"), "line 1: MovingAI header needs integer"),
    ],
)
def test_broken_movingai_maps_name_file_and_line(tmp_path: Path, text: str, where: str) -> None:
    p = tmp_path / "bad.map"
    p.write_text(text)
    with pytest.raises(MapError) as e:
        load_map(p)
    assert str(e.value).startswith(f"{p}: ")
    assert where in str(e.value)


@pytest.mark.parametrize(
    ("edit", "where"),
    [
        (lambda t: t.replace("resolution: 0.05", "resolution: -1"), "line 2: resolution"),
        (lambda t: t.replace("origin: [-1.0, 2.0, 0.0]", "origin: [1, 2]"), "line 3: origin"),
        (lambda t: t + "colour: red\n", "line 7: colour: unknown key"),
        (lambda t: t.replace("image: room.pgm", "image: gone.pgm"), "line 1: image: no such"),
        (lambda t: t.replace("negate: 0", "negate: 2"), "line 4: negate"),
        (lambda t: t.replace("free_thresh: 0.25", "free_thresh: 0.9"), "line 6: free_thresh"),
        (lambda t: t.replace("resolution: 0.05\n", ""), "missing key 'resolution'"),
        (lambda t: t.replace("origin: [", "origin: [[["), "invalid YAML"),
    ],
)
def test_broken_ros_maps_name_file_and_line(tmp_path: Path, edit: object, where: str) -> None:
    yml = write_ros(tmp_path, [[OCC, FREE]])
    yml.write_text(edit(yml.read_text()))  # type: ignore[operator]
    with pytest.raises(MapError) as e:
        load_map(yml)
    assert str(e.value).startswith(f"{yml}: ")
    assert where in str(e.value)


def test_a_corrupt_image_names_the_image_file(tmp_path: Path) -> None:
    yml = write_ros(tmp_path, [[OCC, FREE]])
    (tmp_path / "room.pgm").write_bytes(b"P5 not really")
    with pytest.raises(MapError, match=r"room\.pgm: cannot read the map image"):
        load_map(yml)


def test_unknown_suffix_and_missing_file_are_errors(tmp_path: Path) -> None:
    (tmp_path / "m.xyz").write_text("")
    with pytest.raises(MapError, match=r"unknown map file extension '\.xyz'"):
        load_map(tmp_path / "m.xyz")
    with pytest.raises(MapError, match="no such map file"):
        load_map(tmp_path / "absent.map")


def test_the_warehouse_matches_its_published_description() -> None:
    w = load_map(builtin_map("warehouse-10-20-10-2-1"))
    assert (w.width, w.height) == (161, 63)
    occ = w.occupied
    interior = occ[1:-1, 1:-1]
    assert occ[0].all()
    assert occ[-1].all()
    assert occ[:, 0].all()
    assert occ[:, -1].all()
    labels, shelves = ndimage.label(interior)
    assert shelves == 200  # 20 rows x 10 columns
    sizes = ndimage.sum_labels(interior, labels, index=range(1, shelves + 1))
    assert set(sizes.tolist()) == {20.0}  # 10 x 2 cells each
    assert not interior[:, :25].any()
    assert not interior[:, -25:].any()


@pytest.mark.parametrize(("name", "cell_size"), [("warehouse-10-20-10-2-1", 6), ("crossdock", 3)])
def test_builtin_maps_are_one_connected_region_for_the_paper_robot(
    name: str, cell_size: int
) -> None:
    w = load_map(builtin_map(name), cell_size=cell_size)
    _, regions = ndimage.label(~w.inflated(2), structure=np.ones((3, 3)))
    assert regions == 1


def test_every_builtin_map_loads() -> None:
    for name in BUILTIN_MAPS:
        assert load_map(builtin_map(name)).name == name
    with pytest.raises(MapError, match="no built-in map"):
        builtin_map("nowhere")


def test_robot_in_map_units_converts_to_cells() -> None:
    r = robot_in_cells(RobotConfig(diameter=0.6, max_speed=1.5, max_accel=1.0), 0.2)
    assert (r.diameter, r.max_speed, r.max_accel) == pytest.approx((3.0, 7.5, 5.0))
    assert r.max_yaw_rate == RobotConfig().max_yaw_rate  # angles have no length unit


def test_ros_map_colour_pixels_are_the_mean_of_their_channels(tmp_path: Path) -> None:
    # yellow: mean 170 -> occupancy 0.33, between the thresholds (unknown); luma would say free
    rgb = np.array([[[255, 255, 0], [255, 255, 255]]], dtype=np.uint8)
    Image.fromarray(rgb, mode="RGB").save(tmp_path / "c.png")
    yml = tmp_path / "c.yaml"
    yml.write_text("image: c.png\nresolution: 0.1\norigin: [0, 0, 0]\n")
    assert load_map(yml).occupied.tolist() == [[True, False]]
