-- geoloc map store, schema version 1: map metadata, reference data of the four kinds, their
-- features, the R*Tree footprint index (map-local ENU metres), and the results log.
-- Applied by db/migrations.cc inside one transaction, which then sets PRAGMA user_version = 1.
-- Conventions: angles in degrees, heights WGS84 ellipsoidal metres, quaternions (w, x, y, z),
-- times in seconds (unix epoch where the column says unix). Reference kinds: 1 ortho tile,
-- 2 street view, 3 landmark, 4 marker (geoloc.v1.ReferenceKind).

-- Map-wide key/value metadata (map_id, origin_*, crs, created_utc). `value` has no declared
-- type so REAL and TEXT values keep their storage class.
CREATE TABLE map_meta (
  key TEXT PRIMARY KEY NOT NULL,
  value
) WITHOUT ROWID;

-- Georectified raster tiles; gt0..gt5 are GDAL's geotransform in `crs` units.
CREATE TABLE ortho_tiles (
  id INTEGER PRIMARY KEY,
  name TEXT NOT NULL UNIQUE CHECK (length(name) > 0),
  crs TEXT NOT NULL,
  gt0 REAL NOT NULL, gt1 REAL NOT NULL, gt2 REAL NOT NULL,
  gt3 REAL NOT NULL, gt4 REAL NOT NULL, gt5 REAL NOT NULL,
  width_px INTEGER NOT NULL CHECK (width_px >= 0),
  height_px INTEGER NOT NULL CHECK (height_px >= 0),
  image BLOB NOT NULL
);

-- Geotagged street-level images: camera position, orientation enu_from_cam, pinhole intrinsics.
CREATE TABLE street_views (
  id INTEGER PRIMARY KEY,
  name TEXT NOT NULL,
  latitude_deg REAL NOT NULL CHECK (latitude_deg BETWEEN -90 AND 90),
  longitude_deg REAL NOT NULL CHECK (longitude_deg BETWEEN -180 AND 180),
  height_m REAL NOT NULL,
  q_w REAL NOT NULL, q_x REAL NOT NULL, q_y REAL NOT NULL, q_z REAL NOT NULL,
  fx_px REAL NOT NULL, fy_px REAL NOT NULL, cx_px REAL NOT NULL, cy_px REAL NOT NULL,
  width_px INTEGER NOT NULL CHECK (width_px >= 0),
  height_px INTEGER NOT NULL CHECK (height_px >= 0),
  image BLOB NOT NULL
);

-- Landmark templates and their ground control points (template pixel -> WGS84).
CREATE TABLE landmarks (
  id INTEGER PRIMARY KEY,
  name TEXT NOT NULL,
  image BLOB NOT NULL
);

CREATE TABLE landmark_gcps (
  landmark_id INTEGER NOT NULL REFERENCES landmarks(id) ON DELETE CASCADE,
  idx INTEGER NOT NULL CHECK (idx >= 0),
  u_px REAL NOT NULL, v_px REAL NOT NULL,
  latitude_deg REAL NOT NULL CHECK (latitude_deg BETWEEN -90 AND 90),
  longitude_deg REAL NOT NULL CHECK (longitude_deg BETWEEN -180 AND 180),
  height_m REAL NOT NULL,
  PRIMARY KEY (landmark_id, idx)
);

-- Surveyed fiducial markers: pose enu_from_marker at the marker centre.
CREATE TABLE markers (
  id INTEGER PRIMARY KEY,
  dictionary TEXT NOT NULL CHECK (length(dictionary) > 0),
  marker_id INTEGER NOT NULL CHECK (marker_id >= 0),
  size_m REAL NOT NULL CHECK (size_m > 0),
  latitude_deg REAL NOT NULL CHECK (latitude_deg BETWEEN -90 AND 90),
  longitude_deg REAL NOT NULL CHECK (longitude_deg BETWEEN -180 AND 180),
  height_m REAL NOT NULL,
  q_w REAL NOT NULL, q_x REAL NOT NULL, q_y REAL NOT NULL, q_z REAL NOT NULL,
  UNIQUE (dictionary, marker_id)
);

-- Precomputed features of one reference image per detector.
CREATE TABLE features (
  id INTEGER PRIMARY KEY,
  kind INTEGER NOT NULL CHECK (kind BETWEEN 1 AND 4),
  reference_id INTEGER NOT NULL,
  detector TEXT NOT NULL CHECK (length(detector) > 0),
  params TEXT NOT NULL,
  count INTEGER NOT NULL CHECK (count >= 0),
  keypoints BLOB NOT NULL,
  descriptors BLOB NOT NULL,
  descriptor_bytes INTEGER NOT NULL CHECK (descriptor_bytes >= 0),
  UNIQUE (kind, reference_id, detector)
);

-- Footprint index. footprint_index is the R*Tree (32-bit float bounds, rounded outwards);
-- footprints holds the exact double bounds and which reference each rtree id belongs to.
CREATE VIRTUAL TABLE footprint_index USING rtree(id, min_e, max_e, min_n, max_n);

CREATE TABLE footprints (
  id INTEGER PRIMARY KEY,
  kind INTEGER NOT NULL CHECK (kind BETWEEN 1 AND 4),
  reference_id INTEGER NOT NULL,
  min_e REAL NOT NULL, max_e REAL NOT NULL, min_n REAL NOT NULL, max_n REAL NOT NULL,
  CHECK (min_e <= max_e AND min_n <= max_n),
  UNIQUE (kind, reference_id)
);

-- Deleting a reference removes its footprint (both tables) and its features.
CREATE TRIGGER ortho_tiles_cleanup AFTER DELETE ON ortho_tiles BEGIN
  DELETE FROM footprint_index
    WHERE id IN (SELECT id FROM footprints WHERE kind = 1 AND reference_id = old.id);
  DELETE FROM footprints WHERE kind = 1 AND reference_id = old.id;
  DELETE FROM features WHERE kind = 1 AND reference_id = old.id;
END;
CREATE TRIGGER street_views_cleanup AFTER DELETE ON street_views BEGIN
  DELETE FROM footprint_index
    WHERE id IN (SELECT id FROM footprints WHERE kind = 2 AND reference_id = old.id);
  DELETE FROM footprints WHERE kind = 2 AND reference_id = old.id;
  DELETE FROM features WHERE kind = 2 AND reference_id = old.id;
END;
CREATE TRIGGER landmarks_cleanup AFTER DELETE ON landmarks BEGIN
  DELETE FROM footprint_index
    WHERE id IN (SELECT id FROM footprints WHERE kind = 3 AND reference_id = old.id);
  DELETE FROM footprints WHERE kind = 3 AND reference_id = old.id;
  DELETE FROM features WHERE kind = 3 AND reference_id = old.id;
END;
CREATE TRIGGER markers_cleanup AFTER DELETE ON markers BEGIN
  DELETE FROM footprint_index
    WHERE id IN (SELECT id FROM footprints WHERE kind = 4 AND reference_id = old.id);
  DELETE FROM footprints WHERE kind = 4 AND reference_id = old.id;
  DELETE FROM features WHERE kind = 4 AND reference_id = old.id;
END;

-- Results log. camera is a serialized geoloc.v1.CameraIntrinsics; ended_unix_s 0 while open;
-- last_seq is the highest keyframe seq persisted (0 if none).
CREATE TABLE sessions (
  id INTEGER PRIMARY KEY,
  public_id TEXT NOT NULL UNIQUE CHECK (length(public_id) > 0),
  drone_id TEXT NOT NULL,
  resume_token TEXT NOT NULL UNIQUE CHECK (length(resume_token) > 0),
  camera BLOB NOT NULL,
  started_unix_s REAL NOT NULL,
  ended_unix_s REAL NOT NULL DEFAULT 0,
  last_seq INTEGER NOT NULL DEFAULT 0 CHECK (last_seq >= 0)
);

-- Keyframes received; vo_from_cam is the client's visual-odometry pose. jpeg NULL unless kept.
CREATE TABLE keyframes (
  session_id INTEGER NOT NULL REFERENCES sessions(id) ON DELETE CASCADE,
  seq INTEGER NOT NULL CHECK (seq >= 1),
  timestamp_s REAL NOT NULL,
  received_unix_s REAL NOT NULL,
  q_w REAL NOT NULL, q_x REAL NOT NULL, q_y REAL NOT NULL, q_z REAL NOT NULL,
  t_x REAL NOT NULL, t_y REAL NOT NULL, t_z REAL NOT NULL,
  vo_segment INTEGER NOT NULL CHECK (vo_segment >= 0),
  has_gnss INTEGER NOT NULL CHECK (has_gnss IN (0, 1)),
  gnss_latitude_deg REAL NOT NULL,
  gnss_longitude_deg REAL NOT NULL,
  gnss_height_m REAL NOT NULL,
  gnss_horizontal_sigma_m REAL NOT NULL,
  gnss_vertical_sigma_m REAL NOT NULL,
  image_bytes INTEGER NOT NULL CHECK (image_bytes >= 0),
  detection_count INTEGER NOT NULL CHECK (detection_count >= 0),
  map_point_count INTEGER NOT NULL CHECK (map_point_count >= 0),
  jpeg BLOB,
  PRIMARY KEY (session_id, seq)
);

-- Pose estimates per keyframe seq: enu_from_cam, covariance row-major in ENU metres^2.
CREATE TABLE poses (
  session_id INTEGER NOT NULL REFERENCES sessions(id) ON DELETE CASCADE,
  seq INTEGER NOT NULL CHECK (seq >= 0),
  status INTEGER NOT NULL,
  latitude_deg REAL NOT NULL,
  longitude_deg REAL NOT NULL,
  height_m REAL NOT NULL,
  q_w REAL NOT NULL, q_x REAL NOT NULL, q_y REAL NOT NULL, q_z REAL NOT NULL,
  cov_0 REAL NOT NULL, cov_1 REAL NOT NULL, cov_2 REAL NOT NULL,
  cov_3 REAL NOT NULL, cov_4 REAL NOT NULL, cov_5 REAL NOT NULL,
  cov_6 REAL NOT NULL, cov_7 REAL NOT NULL, cov_8 REAL NOT NULL,
  heading_sigma_deg REAL NOT NULL,
  metric_scale REAL NOT NULL,
  fix_source INTEGER NOT NULL,
  fix_count INTEGER NOT NULL CHECK (fix_count >= 0),
  reason TEXT NOT NULL,
  PRIMARY KEY (session_id, seq)
);

-- Geolocated objects per tracker track.
CREATE TABLE objects (
  session_id INTEGER NOT NULL REFERENCES sessions(id) ON DELETE CASCADE,
  track_id INTEGER NOT NULL CHECK (track_id >= 0),
  class_name TEXT NOT NULL,
  latitude_deg REAL NOT NULL,
  longitude_deg REAL NOT NULL,
  height_m REAL NOT NULL,
  sigma_m REAL NOT NULL,
  observation_count INTEGER NOT NULL CHECK (observation_count >= 0),
  PRIMARY KEY (session_id, track_id)
);
