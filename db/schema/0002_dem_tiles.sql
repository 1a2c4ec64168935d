-- geoloc map store, schema version 2: digital elevation model tiles (terrain heights under the
-- orthophotos, for ground points and ray casts). Not a reference kind, so no footprint R*Tree
-- row: a DEM has few, large tiles and a plain range query on the bounds is enough.
-- heights: width_px * height_px float32 little endian, row-major, WGS84 ellipsoidal metres,
-- NaN = no data. gt0..gt5: GDAL geotransform in `crs` units. min_e..max_n: ENU bounds (metres).
CREATE TABLE dem_tiles (
  id INTEGER PRIMARY KEY,
  name TEXT NOT NULL UNIQUE CHECK (length(name) > 0),
  crs TEXT NOT NULL,
  gt0 REAL NOT NULL, gt1 REAL NOT NULL, gt2 REAL NOT NULL,
  gt3 REAL NOT NULL, gt4 REAL NOT NULL, gt5 REAL NOT NULL,
  width_px INTEGER NOT NULL CHECK (width_px > 0),
  height_px INTEGER NOT NULL CHECK (height_px > 0),
  heights BLOB NOT NULL CHECK (length(heights) = 4 * width_px * height_px),
  min_e REAL NOT NULL, max_e REAL NOT NULL, min_n REAL NOT NULL, max_n REAL NOT NULL,
  CHECK (min_e <= max_e AND min_n <= max_n)
);
CREATE INDEX dem_tiles_east ON dem_tiles (min_e, max_e);
