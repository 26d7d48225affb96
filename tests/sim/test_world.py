"""World: the paper layout, exact box geometry, map I/O and disc collision checks."""

from __future__ import annotations

import math
import pickle
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from PIL import Image

from fleetlight.sim.config import WorldConfig
from fleetlight.sim.world import World, occupancy_boxes

BoolArray = npt.NDArray[np.bool_]

PILLAR_SPANS = [(8, 11), (18, 21), (28, 31), (38, 41)]


def rasterise(boxes: npt.NDArray[np.float64], height: int, width: int) -> npt.NDArray[np.int64]:
    """How many boxes cover each cell (boxes have integer corners)."""
    count = np.zeros((height, width), dtype=np.int64)
    for xmin, ymin, xmax, ymax in boxes.astype(np.int64):
        count[ymin:ymax, xmin:xmax] += 1
    return count


def brute_disc_hits(world: World, x: float, y: float, r: float) -> bool:
    """Whether sample points of the disc land in an occupied cell or outside the map."""
    step = 0.01
    xs = np.arange(x - r, x + r + step, step)
    ys = np.arange(y - r, y + r + step, step)
    gx, gy = np.meshgrid(xs, ys)
    inside_disc = (gx - x) ** 2 + (gy - y) ** 2 <= r * r
    angles = np.linspace(0.0, 2 * math.pi, 2000, endpoint=False)
    px = np.concatenate([gx[inside_disc], x + r * np.cos(angles)])
    py = np.concatenate([gy[inside_disc], y + r * np.sin(angles)])
    cols, rows = np.floor(px).astype(np.int64), np.floor(py).astype(np.int64)
    outside = (cols < 0) | (cols >= world.width) | (rows < 0) | (rows >= world.height)
    if outside.any():
        return True
    return bool(world.occupied[rows, cols].any())


def random_world(seed: int, height: int = 12, width: int = 15, density: float = 0.2) -> World:
    rng = np.random.default_rng(seed)
    return World(occupied=rng.random((height, width)) < density, name=f"random-{seed}")


# -- the paper world ------------------------------------------------------------------------


def test_paper_world_has_border_walls_and_pillars_exactly() -> None:
    expected = np.zeros((50, 50), dtype=bool)
    expected[0, :] = expected[-1, :] = expected[:, 0] = expected[:, -1] = True
    for r0, r1 in PILLAR_SPANS:
        for c0, c1 in PILLAR_SPANS:
            expected[r0:r1, c0:c1] = True
    world = World.paper()
    assert (world.width, world.height, world.name) == (50, 50, "paper")
    np.testing.assert_array_equal(world.occupied, expected)
    assert int(world.occupied.sum()) == 196 + 16 * 9


def test_paper_world_is_four_walls_and_sixteen_pillar_boxes() -> None:
    boxes = World.paper().boxes
    assert boxes.shape == (20, 4)
    assert boxes.dtype == np.float64
    sizes = sorted(((xmax - xmin), (ymax - ymin)) for xmin, ymin, xmax, ymax in boxes)
    assert sizes.count((3.0, 3.0)) == 16
    pillars = {tuple(b) for b in boxes.tolist() if b[2] - b[0] == 3 and b[3] - b[1] == 3}
    assert pillars == {(c0, r0, c1, r1) for r0, r1 in PILLAR_SPANS for c0, c1 in PILLAR_SPANS}


def test_paper_world_follows_its_config() -> None:
    cfg = WorldConfig(size=30, pillar_rows=2, pillar_cols=3, pillar_size=2, pillar_gap=4, border=2)
    world = World.paper(cfg)
    assert (world.width, world.height) == (30, 30)
    # rows: span 2*2 + 4 = 8, offset 11; columns: span 3*2 + 2*4 = 14, offset 8
    pillars = world.occupied[2:-2, 2:-2].copy()
    expected = np.zeros((30, 30), dtype=bool)
    for r0 in (11, 17):
        for c0 in (8, 14, 20):
            expected[r0 : r0 + 2, c0 : c0 + 2] = True
    np.testing.assert_array_equal(pillars, expected[2:-2, 2:-2])
    assert world.occupied[:2].all()
    assert world.occupied[:, -2:].all()


def test_paper_world_is_shared_per_config() -> None:
    assert World.paper() is World.paper(WorldConfig())


def test_paper_world_rejects_pillars_that_do_not_fit() -> None:
    with pytest.raises(ValueError, match="span 33 cells, more than the map size 30"):
        World.paper(WorldConfig(size=30))


def test_paper_world_without_border_or_pillars() -> None:
    world = World.paper(WorldConfig(size=10, border=0, pillar_rows=0, pillar_cols=0))
    assert not world.occupied.any()
    assert world.boxes.shape == (0, 4)


# -- boxes ----------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(20))
def test_boxes_cover_exactly_the_occupied_cells_once(seed: int) -> None:
    world = random_world(seed, density=0.1 + 0.04 * seed)
    count = rasterise(world.boxes, world.height, world.width)
    np.testing.assert_array_equal(count, world.occupied.astype(np.int64))


@settings(max_examples=200, deadline=None)
@given(arrays(np.bool_, st.tuples(st.integers(1, 12), st.integers(1, 12))))
def test_boxes_cover_any_grid_exactly(grid: BoolArray) -> None:
    boxes = occupancy_boxes(grid)
    np.testing.assert_array_equal(rasterise(boxes, *grid.shape), grid.astype(np.int64))


def test_boxes_merge_a_solid_block_into_one() -> None:
    grid = np.zeros((6, 7), dtype=bool)
    grid[1:5, 2:6] = True
    assert occupancy_boxes(grid).tolist() == [[2.0, 1.0, 6.0, 5.0]]


def test_boxes_pick_columns_when_that_gives_fewer() -> None:
    # A comb hanging from the top row: row-wise greedy takes the three teeth whole and then
    # needs two pieces of the top row (5 boxes); column-wise needs 4. Either way round.
    comb = World.from_text("#####\n#.#.#\n#.#.#\n#.#.#").occupied
    assert len(occupancy_boxes(comb)) == 4
    assert len(occupancy_boxes(comb.T)) == 4


def test_world_arrays_are_read_only() -> None:
    world = World.paper()
    for array in (world.occupied, world.boxes, world.inflated(2)):
        with pytest.raises(ValueError, match="read-only"):
            array[0, 0] = 0


def test_world_copies_its_input() -> None:
    grid = np.zeros((3, 3), dtype=bool)
    world = World(occupied=grid)
    grid[1, 1] = True
    assert not world.occupied.any()


def test_world_accepts_zero_one_grids_and_rejects_others() -> None:
    assert World(occupied=np.array([[0, 1]])).occupied.tolist() == [[False, True]]
    with pytest.raises(ValueError, match="0/1"):
        World(occupied=np.array([[0, 2]]))
    with pytest.raises(ValueError, match="2-D"):
        World(occupied=np.zeros(4, dtype=bool))
    with pytest.raises(ValueError, match="non-empty"):
        World(occupied=np.zeros((0, 3), dtype=bool))


def test_world_equality_hash_and_pickle() -> None:
    world = World.paper()
    same = World(occupied=world.occupied, name="paper")
    assert world == same
    assert hash(world) == hash(same)
    assert world != World(occupied=world.occupied, name="other")
    back = pickle.loads(pickle.dumps(world))
    assert back == world
    assert not back.occupied.flags.writeable
    np.testing.assert_array_equal(back.boxes, world.boxes)


# -- inflation and free cells ---------------------------------------------------------------


def test_inflation_is_a_euclidean_disc() -> None:
    grid = np.zeros((21, 21), dtype=bool)
    grid[10, 10] = True
    world = World(occupied=grid)
    rows, cols = np.mgrid[0:21, 0:21]
    for k in (1, 2, 3, 4):
        near_outside = (
            (rows < k) | (cols < k) | (rows >= 21 - k) | (cols >= 21 - k)
        )  # the outside counts as occupied
        disc = (rows - 10) ** 2 + (cols - 10) ** 2 <= k * k
        np.testing.assert_array_equal(world.inflated(k), disc | near_outside)


def test_inflation_of_the_paper_world_grows_walls_and_pillars() -> None:
    inflated = World.paper().inflated(2)
    assert inflated[:3].all()
    assert not inflated[3, 3:47].any()
    # Pillar rows [8, 11) grown by 2: rows 6..12 at a pillar column, corners rounded.
    assert inflated[6:13, 9].all()
    assert not inflated[5, 9]
    assert not inflated[6, 6]  # sqrt(8) > 2 from the pillar corner cell (8, 8)


def test_inflation_zero_is_the_occupancy_and_results_are_memoised() -> None:
    world = random_world(1)
    assert world.inflated(0) is world.occupied
    assert world.inflated(2) is world.inflated(2)


def test_inflation_rejects_negative_cells() -> None:
    with pytest.raises(ValueError, match=">= 0"):
        World.paper().inflated(-1)


def test_free_cells_are_col_row_of_the_free_inflated_cells() -> None:
    world = World.paper()
    free = world.free_cells(2)
    assert free.shape == (int((~world.inflated(2)).sum()), 2)
    assert free.dtype == np.int64
    assert not world.inflated(2)[free[:, 1], free[:, 0]].any()
    assert World.from_text("#.\n..").free_cells().tolist() == [[0, 0], [1, 0], [1, 1]]


# -- text and image maps --------------------------------------------------------------------


def test_text_first_line_is_the_highest_row() -> None:
    world = World.from_text("#..\n...\n..#\n")
    assert world.height == 3
    assert world.width == 3
    assert world.occupied[2, 0]
    assert world.occupied[0, 2]
    assert int(world.occupied.sum()) == 2


def test_text_accepts_all_documented_characters() -> None:
    world = World.from_text("1#\n0.\n  ")
    assert world.occupied.tolist() == [[False, False], [False, False], [True, True]]


def test_text_round_trip() -> None:
    world = random_world(7)
    back = World.from_text(world.to_text(), name=world.name)
    assert back == world


def test_paper_world_round_trips_through_text() -> None:
    assert World.from_text(World.paper().to_text(), name="paper") == World.paper()


def test_text_ignores_empty_lines_around_the_map() -> None:
    assert World.from_text("\n\n#.\n..\n\n").occupied.shape == (2, 2)


def test_text_ragged_line_names_line_and_column() -> None:
    with pytest.raises(ValueError, match=r"line 3, column 3: ragged row of 2 cells, expected 4"):
        World.from_text("####\n#..#\n#.\n####")


def test_text_unknown_character_names_line_and_column() -> None:
    with pytest.raises(ValueError, match=r"line 2, column 3: unknown map character 'x'"):
        World.from_text("....\n..x.\n....")


def test_text_empty_map_raises() -> None:
    with pytest.raises(ValueError, match="no rows"):
        World.from_text("\n\n")


def test_text_reads_movingai_maps() -> None:
    text = "type octile\nheight 2\nwidth 3\nmap\n@.T\n..G\n"
    world = World.from_text(text)
    assert world.occupied.tolist() == [[False, False, False], [True, False, True]]


def test_movingai_size_mismatch_raises() -> None:
    with pytest.raises(ValueError, match="header says 3 x 3"):
        World.from_text("type octile\nheight 3\nwidth 3\nmap\n@.T\n..G\n")


def write_png(path: Path, grey: npt.NDArray[np.uint8], mode: str = "L") -> None:
    Image.fromarray(grey).convert(mode).save(path)


def test_image_dark_pixels_are_occupied_and_top_row_is_highest(tmp_path: Path) -> None:
    grey = np.full((3, 4), 255, dtype=np.uint8)
    grey[0, 0] = 0  # top-left pixel: highest row, first column
    grey[2, 3] = 100  # bottom-right, darker than half
    grey[1, 1] = 200  # light grey stays free
    path = tmp_path / "tiny.png"
    write_png(path, grey)
    world = World.from_image(path)
    assert (world.width, world.height, world.name) == (4, 3, "tiny")
    expected = np.zeros((3, 4), dtype=bool)
    expected[2, 0] = True
    expected[0, 3] = True
    np.testing.assert_array_equal(world.occupied, expected)


def test_image_threshold(tmp_path: Path) -> None:
    grey = np.array([[50, 150, 250]], dtype=np.uint8)
    path = tmp_path / "ramp.png"
    write_png(path, grey)
    assert World.from_image(path, threshold=0.1).occupied.tolist() == [[False, False, False]]
    assert World.from_image(path, threshold=0.7).occupied.tolist() == [[True, True, False]]
    with pytest.raises(ValueError, match="threshold"):
        World.from_image(path, threshold=0.0)


def test_sixteen_bit_images_use_their_full_range(tmp_path: Path) -> None:
    path = tmp_path / "deep.png"
    Image.fromarray(np.array([[0, 30000, 40000, 65535]], dtype=np.uint16)).save(path)
    assert World.from_image(path).occupied.tolist() == [[True, True, False, False]]


def test_image_round_trip_of_the_paper_world(tmp_path: Path) -> None:
    grey = np.where(World.paper().occupied[::-1], 0, 255).astype(np.uint8)
    path = tmp_path / "paper.png"
    write_png(path, grey, mode="RGB")
    assert World.from_image(path) == World.paper()


@pytest.mark.parametrize("suffix", [".png", ".pgm", ".bmp"])
def test_load_dispatches_images_on_extension(tmp_path: Path, suffix: str) -> None:
    world = random_world(3)
    path = tmp_path / f"random-3{suffix}"
    write_png(path, np.where(world.occupied[::-1], 0, 255).astype(np.uint8))
    assert World.load(path) == world


@pytest.mark.parametrize("suffix", [".txt", ".map", ".TXT"])
def test_load_dispatches_text_on_extension(tmp_path: Path, suffix: str) -> None:
    world = random_world(4)
    path = tmp_path / f"random-4{suffix}"
    path.write_text(world.to_text(), encoding="utf-8")
    assert World.load(path) == world


def test_load_rejects_unknown_extensions(tmp_path: Path) -> None:
    path = tmp_path / "map.yaml"
    path.write_text("#\n", encoding="utf-8")
    with pytest.raises(ValueError, match=r"unknown map file extension '\.yaml'"):
        World.load(path)


# -- disc collisions ------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(6))
def test_disc_collides_agrees_with_sampling(seed: int) -> None:
    world = random_world(seed, density=0.08)
    rng = np.random.default_rng(100 + seed)
    for _ in range(60):
        x, y = rng.uniform(-1, world.width + 1), rng.uniform(-1, world.height + 1)
        r = rng.uniform(0.2, 2.5)
        exact = world.disc_collides(x, y, r)
        # Sampling misses grazing overlaps, so compare against a slightly smaller and a
        # slightly larger disc.
        if brute_disc_hits(world, x, y, r * 0.97):
            assert exact, (x, y, r)
        if exact:
            assert brute_disc_hits(world, x, y, r * 1.03), (x, y, r)


@pytest.mark.parametrize("seed", range(6))
def test_discs_collide_matches_disc_collides(seed: int) -> None:
    world = random_world(seed, density=0.1)
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-1, 16, size=(500, 2))
    r = rng.uniform(0.1, 3.0, size=500)
    expected = [world.disc_collides(x, y, rr) for (x, y), rr in zip(xy, r, strict=True)]
    assert world.discs_collide(xy, r).tolist() == expected


def test_disc_touching_an_obstacle_does_not_collide() -> None:
    world = World.paper()
    # Left wall ends at x = 1; pillar (8, 8)-(11, 11) starts at x = 8.
    assert not world.disc_collides(2.5, 25.0, 1.5)
    assert world.disc_collides(2.4999, 25.0, 1.5)
    assert not world.disc_collides(6.5, 9.5, 1.5)
    assert world.disc_collides(6.5001, 9.5, 1.5)
    # Diagonal to the pillar corner (8, 8).
    d = 1.5 / math.sqrt(2)
    assert not world.disc_collides(8 - d - 1e-9, 8 - d - 1e-9, 1.5)
    assert world.disc_collides(8 - d + 1e-6, 8 - d + 1e-6, 1.5)
    assert world.discs_collide([[2.5, 25.0], [2.4999, 25.0]], 1.5).tolist() == [False, True]


def test_disc_leaving_a_borderless_map_collides() -> None:
    world = World(occupied=np.zeros((10, 10), dtype=bool))
    assert not world.disc_collides(5.0, 5.0, 1.5)
    assert not world.disc_collides(1.5, 8.5, 1.5)
    assert world.disc_collides(1.4, 5.0, 1.5)
    assert world.disc_collides(5.0, 8.6, 1.5)
    assert world.discs_collide([[5.0, 5.0], [1.4, 5.0], [5.0, 8.6]], 1.5).tolist() == [
        False,
        True,
        True,
    ]


def test_non_finite_positions_collide() -> None:
    world = World.paper()
    assert world.disc_collides(math.nan, 25.0, 1.0)
    assert world.discs_collide([[math.nan, 25.0], [25.0, math.inf]], 1.0).tolist() == [True, True]


def test_disc_radius_must_be_positive() -> None:
    world = World.paper()
    with pytest.raises(ValueError, match="radius"):
        world.disc_collides(25.0, 25.0, 0.0)
    with pytest.raises(ValueError, match="radius"):
        world.discs_collide([[25.0, 25.0]], [-1.0])


def test_discs_collide_checks_shape_and_handles_no_discs() -> None:
    world = World.paper()
    assert world.discs_collide(np.empty((0, 2)), 1.5).shape == (0,)
    with pytest.raises(ValueError, match=r"shape \(n, 2\)"):
        world.discs_collide([1.0, 2.0], 1.5)
