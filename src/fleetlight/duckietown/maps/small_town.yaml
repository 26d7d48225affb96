# A small Duckietown (7 x 7 tiles of 0.585 m, 4.095 m square): an outer loop, a cross road,
# four 3-way intersections and one 4-way in the middle. gym-duckietown map format: row 0 is
# the northern row; the orientation is the direction of travel onto the tile.
tiles:
- [floor, floor       , floor     , floor      , floor     , floor       , floor]
- [floor, curve_left/W, straight/W, 3way_left/W, straight/W, curve_left/N, floor]
- [floor, straight/S  , grass     , straight/N , grass     , straight/N  , floor]
- [floor, 3way_left/S , straight/E, 4way       , straight/E, 3way_left/N , floor]
- [floor, straight/S  , grass     , straight/S , grass     , straight/N  , floor]
- [floor, curve_left/S, straight/E, 3way_left/E, straight/E, curve_left/E, floor]
- [floor, floor       , floor     , floor      , floor     , floor       , floor]

objects:
- kind: duckie
  pos: [2.5, 2.5]
  rotate: 0
  height: 0.08

tile_size: 0.585
