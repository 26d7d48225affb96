# A figure of eight (7 x 7 tiles of 0.585 m): two loops through one 4-way intersection,
# left and right curves. gym-duckietown map format: row 0 is the northern row; the
# orientation is the direction of travel onto the tile.
tiles:
- [floor, floor       , floor       , floor       , floor     , floor        , floor]
- [floor, curve_left/W, straight/W  , curve_left/N, floor     , floor        , floor]
- [floor, straight/S  , grass       , straight/N  , floor     , floor        , floor]
- [floor, curve_left/S, straight/E  , 4way        , straight/E, curve_right/E, floor]
- [floor, floor       , floor       , straight/S  , grass     , straight/N   , floor]
- [floor, floor       , floor       , curve_right/W, straight/W, curve_right/S, floor]
- [floor, floor       , floor       , floor       , floor     , floor        , floor]
tile_size: 0.585
