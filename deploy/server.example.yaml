# geoloc-server configuration (geoloc-server --config deploy/server.example.yaml): every key with
# its default (server/server_options_test.cc checks this file against the option registry).
# Regenerate with: geoloc-server --dump-config --map /var/lib/geoloc/map.sqlite
# Every key is also a flag (`geoloc-server --help`: ortho.min_inliers is --ortho-min-inliers);
# flags given on the command line win over this file. Heights are WGS84 ellipsoidal.
# SQLite map file (created by geoloc-map init)
map: /var/lib/geoloc/map.sqlite
# Results log (sessions, keyframes, poses, objects): empty = the map file; sqlite:///abs/path; postgresql://user@host:port/db shared by replicas
results_store: ""
# host:port to serve on; port 0 picks a free one
listen: "127.0.0.1:50051"
# If set, the chosen port is written to this file
port_file: ""
# Engine pool size, [1, 256]; heavy work never runs on gRPC threads
worker_threads: 2
# Pool queue bound; beyond it requests get RESOURCE_EXHAUSTED
max_queued_tasks: 256
# Per session: reads pause beyond this many queued keyframes (backpressure)
max_inflight_keyframes: 8
# Concurrent Fly streams
max_sessions: 64
# Largest accepted message, MiB, (0, 1024]
max_message_mib: 16
# Keep keyframe JPEGs when a client asks (SessionStart.store_images)
store_images: false
# gRPC server reflection (grpcurl); off in production
reflection: false
# Drain time on SIGINT/SIGTERM before streams are cancelled, seconds
shutdown_deadline_s: 10

tls:
  # PEM certificate chain: serve TLS (with tls.key)
  cert: ""
  # PEM private key of tls.cert
  key: ""
  # PEM CA bundle: require and verify client certificates (mTLS)
  client_ca: ""
  # Serve plaintext on a non-loopback address (only behind a TLS-terminating proxy)
  allow_insecure: false

auth:
  # CSV drone_id,role,token_sha256 (role drone|admin): every call needs 'authorization: Bearer <token>' and a drone flies only as itself; with tls.client_ca, certificates' common names are drone ids too
  tokens_file: ""

admission:
  # LocalizeFrame + map calls queued or running; beyond: RESOURCE_EXHAUSTED (a budget of their own, so unary floods cannot refuse Fly streams)
  max_unary_inflight: 8
  # Fly streams open from one client address (0: no limit)
  max_streams_per_peer: 32
  # A Fly stream that sends no SessionStart within this is closed (DEADLINE_EXCEEDED)
  start_timeout_s: 10
  # A session that sends nothing for this long is closed (it stays resumable)
  idle_timeout_s: 60
  # A keyframe that waited longer for its turn is answered fusion-only, marked degraded (engines skipped); 0 = never
  max_queue_wait_ms: 1000
  # A real-time keyframe whose lateness against its capture clock plus the session's expected engine time passes this is answered fusion-only, marked degraded; 0 = off
  pose_deadline_ms: 800
  # Threads that validate, persist and ack keyframes ahead of the engines' turns
  ingest_threads: 2
  # Workers beyond worker_threads for turns without engines (fusion-only answers, map calls); engine turns run on at most worker_threads workers at once
  answer_threads: 1
  # Engine lanes kept for real-time keyframes: class-1 engine turns (replays faster than real time, LocalizeFrame) run on at most max(1, worker_threads - this)
  reserved_engine_lanes: 1
  # OS nice value of a worker while it runs a class-1 engine turn (Linux, per thread; needs CAP_SYS_NICE or RLIMIT_NICE to restore it); 0 = off
  background_nice: 10
  # A resume token expires this long after its session's last keyframe, seconds
  resume_ttl_s: 86400
  # HTTP/2 streams per client connection (SETTINGS_MAX_CONCURRENT_STREAMS)
  max_concurrent_streams: 100
  # Server keepalive ping interval on idle connections, seconds
  keepalive_time_s: 30
  # A connection whose keepalive ping is not answered in this is closed, seconds
  keepalive_timeout_s: 10
  # Free heap pages handed back to the system this often (after stream bursts such as an HTTP/2 rapid reset), seconds; 0 = never
  malloc_trim_interval_s: 10

limits:
  # Camera width * height, pixels
  max_image_pixels: 24000000
  # JPEG bytes per keyframe or LocalizeFrame request
  max_image_bytes: 8388608
  # Scans in a progressive JPEG (baseline has 1, libjpeg progressive 10)
  max_jpeg_scans: 16
  # Detections per keyframe
  max_detections: 256
  # VO map point observations per keyframe
  max_map_points: 8192
  # Precomputed keypoints per keyframe
  max_features: 65536
  # Bytes of a detection's class name
  max_class_name_bytes: 64

log:
  # Least severe level logged: debug, info, warning or error
  level: info
  # Log one JSON object per line on stderr (for log shippers)
  json: false

fusion:
  # Fusion method: robust Sim(3) pose graph, or seed 000's eq. 3 scale
  method: pose_graph
  # VO edges: per-keyframe log-scale random walk, or one scale per segment
  vo_edge_model: sim3
  # Robust loss on fix / GNSS priors
  robust_loss: cauchy
  # Robust loss scale, sigmas
  robust_loss_scale: 3
  # Fixes with a larger whitened residual (or Mahalanobis distance) are not used
  outlier_gate_sigma: 5
  # VO rotation noise
  vo_rotation_sigma_deg_per_sqrt_100m: 0.5
  # VO rotation noise floor per edge
  vo_rotation_sigma_floor_deg: 0.02
  # VO translation noise, of step length
  vo_translation_sigma_fraction: 0.02
  # VO translation noise floor per edge
  vo_translation_sigma_floor_m: 0.02
  # Log-scale random walk (sim3 edges)
  scale_walk_sigma_per_sqrt_100m: 0.03
  # Learn the session's scale-walk rate from each full solve (blended with the prior)
  learn_scale_walk: true
  # Stretch the log-scale change is measured over
  scale_walk_learning_stretch_m: 100
  # Weight of the prior rate, in 100 m of data
  scale_walk_prior_weight_100m: 3
  # Learnt rate at least this x the prior
  scale_walk_learned_min_factor: 0.5
  # Learnt rate at most this x the prior
  scale_walk_learned_max_factor: 5
  # Live filter's rate = learnt rate x this
  scale_walk_live_inflation: 2
  # Fixes needed to initialise a VO segment
  min_fixes_to_initialize: 3
  # Robust Umeyama inlier threshold
  init_inlier_threshold_m: 10
  # RMS spread of the fixes along the track
  init_min_spread_m: 10
  # Below: collinear fixes, needing fix rotations or attitude
  init_min_lateral_spread_m: 4
  # Initialisation RANSAC iterations
  init_ransac_iterations: 300
  # Per-keyframe solve over the newest keyframes
  sliding_window_keyframes: 20
  # Solver iterations per window solve
  window_max_iterations: 5
  # Window reaches back to the last fix (bounded)
  max_window_extension: 300
  # Solver iterations of a full optimization
  full_max_iterations: 30
  # Full optimizations at least this many keyframes apart
  full_optimization_min_interval: 10
  # ... and this fraction of the keyframes so far
  full_optimization_interval_fraction: 0.01
  # An unsolved snapshot is solved by the keyframe this many later
  full_optimization_lag_keyframes: 3
  # Full optimization covers the newest N keyframes; 0 = all
  full_max_keyframes: 4000
  # Corrections reported beyond this move
  changed_pose_threshold_m: 0.05
  # ... or this rotation
  changed_pose_threshold_deg: 0.1
  # GNSS as absolute priors (robust loss)
  use_gnss: true
  # Height observations as vertical priors (robust loss)
  use_height: true
  altitude:
    # Fuse AltitudeObservation barometric heights
    use_barometric: true
    # Barometric height 1-sigma (noise + offset), m
    barometric_sigma_m: 1.5
    # Fuse AltitudeObservation AGL over the map's DEM
    use_agl: true
    # AGL (rangefinder) 1-sigma, m
    agl_sigma_m: 0.3
    # DEM height 1-sigma under an AGL, m
    dem_sigma_m: 1
    # AGL without GNSS: horizontal sigma of one step since the newest pose, m
    agl_motion_sigma_m: 5
  # GNSS may initialise a segment without fixes
  initialize_from_gnss: true
  # IMU tilt (and yaw if given) priors
  use_attitude: true
  # New GNSS priors that request a full optimization
  gnss_full_optimization_interval: 10
  # VO reset bridge: largest speed across a reset
  bridge_max_speed_mps: 15
  # VO reset bridge: rotation sigma
  bridge_rotation_sigma_deg: 15
  # LOCALIZED needs an absolute constraint within this time
  localized_max_time_from_fix_s: 10
  # ... and a horizontal sigma below this
  localized_max_sigma_m: 10
  paper:
    # paper method: scale chosen when sigma/mean <= r_in
    r_in: 0.04
    # paper method: scale reset when sigma/mean >= r_out
    r_out: 0.02
    # paper method: eq. (1) noise of d_s, VO units
    sigma_s: 0.05
    # paper method: eq. (1) noise of d_g, metres
    sigma_g_m: 3
    # paper method: a new fix pairs with the previous one this far away
    min_pair_distance_m: 20
    # paper method: eq. (5) edge sigma
    edge_sigma: 1

ortho:
  # Orthophoto registration of JPEG keyframes
  enabled: true
  features:
    # Keyframe feature detector
    detector: SIFT
    # Keyframe features (strongest); 0 = no limit
    max_features: 2000
    # ASIFT tilts; 0 = off
    affine_tilts: 0
    # SIFT contrast threshold
    sift_contrast_threshold: 0.02
    # CLAHE clip limit of the grey image before detection (0 = off)
    clahe_clip_limit: 2
    # CLAHE tile side, pixels
    clahe_tile_px: 128
    # AKAZE detector threshold
    akaze_threshold: 0.0005
    # ORB FAST threshold
    orb_fast_threshold: 10
  # RootSIFT descriptors
  root_sift: true
  # Map-side extraction when no features are stored
  tile_max_features: 4000
  matching:
    # Lowe ratio; 1 = off
    ratio: 0.8
    # Keep only mutual nearest neighbours
    mutual: true
    # KD-tree from this many train rows
    flann_min_train: 3000
    # FLANN trees
    flann_trees: 4
    # FLANN checks
    flann_checks: 64
    # Seed of the KD-tree construction
    seed: 0
  # Image-to-ortho model
  model: homography
  # Robust estimator (OpenCV USAC)
  usac_method: magsac
  # Inlier threshold, keyframe pixels
  ransac_threshold_px: 3
  # Robust estimator iterations
  ransac_max_iterations: 5000
  # Robust estimator confidence
  ransac_confidence: 0.999
  # Inlier floor below which no count is evidence
  min_inliers: 8
  # Accept when log10 NFA of the inlier set is below this
  max_log_nfa: -8
  # Least inlier ratio
  min_inlier_ratio: 0.08
  # Edge-correlation check (unguided)
  min_edge_correlation: 0.1
  # Largest singular value ratio of the image->ground map
  max_anisotropy: 8
  # Footprint scale vs expectation (altitude known)
  max_scale_error: 2.5
  # Search radius, prior sigmas
  search_sigma_factor: 3
  # Search radius floor
  min_search_radius_m: 10
  # Search radius ceiling
  max_search_radius_m: 100
  # Footprint radius without altitude
  default_footprint_radius_m: 60
  # Largest footprint radius
  max_footprint_radius_m: 5000
  # Keyframe resampled to this times the ortho GSD
  matching_gsd_ratio: 0.7
  # Rectify onto the ground by the attitude prior
  rectify_with_attitude: true
  # Rectified view north-up (false: image axes)
  rectify_north_up: true
  # Working resolution: least footprint span, pixels
  min_view_px: 480
  # Working resolution: largest ortho upsampling
  max_ortho_upsample: 4
  # Features per 1024^2 px of upsampled ortho
  upsampled_max_features: 16000
  # Upsampled-ortho feature cells cached; 0 = none
  rendered_cache_cells: 384
  # Upsampled-ortho feature cells: at most this many MiB (0: no byte cap)
  rendered_cache_mib: 256
  # Heading sigma above which the prior's yaw is not trusted for guided matching
  max_guided_yaw_sigma_deg: 10
  # Match guided by the prior
  guided_matching: true
  # Guided matching radius floor
  guided_min_radius_m: 4
  # Lowe ratio among the guided candidates
  guided_ratio: 0.9
  # Guided radius beyond which a voted shift recentres
  recentre_radius_m: 8
  # Inlier floor of guided registrations
  min_inliers_guided: 8
  # Edge-correlation check on guided ones too
  edge_check_guided: false
  # Largest deviation from the attitude prior
  max_attitude_deviation_deg: 3
  # PnP with the attitude prior as a soft term
  use_attitude_prior_in_pose: true
  # sub-pixel refinement of the inliers' ortho positions (kept when it lowers the RMS)
  refine_points: true
  refinement:
    # refinement template half side, pixels
    patch_radius_px: 8
    # refinement shift search half width, pixels
    search_px: 3
    # refinement peak correlation needed
    min_zncc: 0.6
  # AGL hypotheses tried without altitude, metres
  scale_search_agl_m: [30, 60, 120, 15]
  # Drop keypoints on roads (needs a semantic layer)
  filter_roads: false
  # Drop keypoints on buildings (needs a semantic layer)
  filter_buildings: false
  # Drop keypoints inside detection boxes
  filter_vehicles: false
  # Growth of the detection boxes, pixels
  vehicle_margin_px: 4
  # PnP skips inliers inside detection boxes
  exclude_vehicles_from_pose: true
  # ... unless fewer than this would remain
  min_pose_points: 8
  # PnP camera this many sigmas below the prior height: inliers lifted (roofs on a terrain-only DEM), height from the prior; 0 = off
  raised_surface_sigmas: 4
  # ... and at least this far below, metres
  raised_surface_min_m: 3
  # Nearest tiles kept per registration
  max_tiles: 64
  # Map features kept per registration
  max_reference_features: 60000
  # Decoded tiles kept in the LRU cache
  cache_tiles: 128
  # And at most this many MiB of decoded tiles, least recently used evicted first (0: no byte cap)
  cache_mib: 1024
  # Ground height without DEM and without AGL (ENU up)
  flat_ground_up_m: 0
  # Floor of the covariance's pixel sigma
  min_reprojection_sigma_px: 0.5
  # Ortho georeference accuracy added to the covariance, metres
  ortho_georeference_sigma_m: 0
  # Fraction of the ortho GSD added likewise
  ortho_gsd_sigma_fraction: 0.5
  # Seed of every random choice of the registrar
  rng_seed: 0

landmark:
  # Landmark recognition (seed 003) where the map holds landmarks
  enabled: true
  # Templates verified per keyframe
  max_candidates: 100
  # Candidate search radius, prior sigmas
  search_sigma_factor: 3
  # Candidate search radius beyond the prior's
  footprint_radius_m: 300
  # Without a position prior: every template
  global_search: true
  recognizer:
    # Least inliers of a recognition
    min_inliers: 10
    # Accept when log10 NFA is below this
    max_log_nfa: -2
    # Edge-correlation guard (seed 003)
    edge_threshold: 0.2
    # Inlier threshold, keyframe pixels
    ransac_threshold_px: 3

marker:
  # ArUco detection of the map's surveyed markers (seed 002) -> camera fixes
  enabled: true
  # Markers within this many prior sigmas ...
  search_sigma_factor: 3
  # ... plus this range of the prior
  visibility_m: 60
  # Without a position prior: every marker
  global_search: true
  # Surveyed marker centre 1-sigma
  survey_position_sigma_m: 0.02
  # Surveyed marker orientation 1-sigma
  survey_rotation_sigma_deg: 0.6
  detector:
    # Largest corner RMS of a pose
    max_reprojection_px: 3
    # Smaller detections are dropped
    min_side_px: 8
  # Printed size of markers not in the map (PnP depth); 0: unknown, rays only
  unknown_size_m: 0
  # Geolocate markers not in the map over a session's keyframes -> ObjectUpdates
  geolocate_unknown: true
  session:
    # Keyframes that must see an unknown marker before it is geolocated
    min_keyframes: 3
    # Refuse an unknown marker whose rays span less than this angle
    min_baseline_deg: 2
    # Floor of the camera position sigma per axis used for unknown markers
    camera_sigma_floor_m: 0.05

objects:
  rays:
    # Geolocate the client's detection tracks in keyframes without an ortho registration by the convergence of their box-centre rays from the session's answered poses -> ObjectUpdates
    enabled: true
    # Keyframes that must see a track before it is geolocated
    min_keyframes: 3
    # Refuse a track whose inlier rays span less than this angle
    min_baseline_deg: 3
    # Floor of the camera position sigma per axis in a track's covariance
    camera_sigma_floor_m: 0.05
    # Floor of the camera rotation sigma per axis in a track's covariance
    rotation_sigma_floor_deg: 0.05
    # A track is answered again when it moves beyond its sigma, its sigma falls below this fraction of the last one answered ...
    update_sigma_ratio: 0.8
    # ... or it rests on this many times the keyframes of the last one answered
    update_keyframe_ratio: 2

streetview:
  # Place recognition against the map's street views (seed 000) -> rotation + ray fixes; loads every street view's features at start
  enabled: true
