// Posed frame cameras read from orthority's parameter files (the conventions of
// orthority_aerial_testdata/io/): interior parameters (orthority YAML, legacy simple-ortho
// config.yaml, OpenSfM/ODM reconstruction.json cameras) and exterior parameters (xyz_opk CSV with
// an optional .prj, lla_rpy CSV, OpenSfM shots). Conventions, as orthority defines them:
//   - world: a projected CRS, x east, y north, z up (the DEM's vertical datum).
//   - omega/phi/kappa rotate PATB camera axes (x right, y up, z back) to world:
//     world_from_patb = Rx(omega) Ry(phi) Rz(kappa).
//   - roll/pitch/yaw rotate body (x front, y right, z down) to NED: Rz(yaw) Ry(pitch) Rx(roll);
//     the camera sits in the body as patb -> body = [[0,1,0],[1,0,0],[0,0,-1]] (image top = front,
//     looking down at zero angles); NED -> world uses the grid north at the camera.
//   - focal length and sensor size share units; without a sensor size the focal length is
//     normalised by the larger image side; principal point offsets cx, cy are normalised by the
//     larger side from the image centre ((size - 1) / 2, pixel centres at integers).
// Cameras here are OpenCV axes (x right, y down, z forward): world_from_cam.
#pragma once

#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "common/geo/geodetic.h"
#include "common/geometry/rigid3.h"
#include "engine/localization/ortho_types.h"

namespace geoloc {

struct PosedFrame {
  std::string name;        // image file stem, e.g. "3324c_2015_1004_05_0182_RGB"
  std::string camera_id;   // key into the interior parameters ("" = the only camera)
  std::string world_crs;   // projected CRS of the pose
  Rigid3d world_from_cam;  // OpenCV camera -> world CRS metres
};

// world_from_patb of omega, phi, kappa in degrees, and back (degrees).
Eigen::Matrix3d WorldFromPatb(double omega_deg, double phi_deg, double kappa_deg);
Eigen::Vector3d OpkDeg(const Eigen::Matrix3d& world_from_patb);
// OpenCV camera axes from PATB axes (diag(1, -1, -1), its own inverse).
Eigen::Matrix3d PatbFromCv();

// A camera model from orthority interior parameters; `distortion` holds OpenCV-ordered
// coefficients (k1, k2, p1, p2, k3, ...), empty for pinhole. INVALID_ARGUMENT on bad values.
absl::StatusOr<CameraModel> OrthorityCamera(int width, int height, double focal_x, double focal_y,
                                            double sensor_w, double sensor_h, double cx_norm,
                                            double cy_norm, const std::vector<double>& distortion);

// Interior parameters by camera id from an orthority YAML file (nested, flat or the legacy
// `camera:` config.yaml) or an OpenSfM reconstruction.json / ODM cameras.json (by extension).
absl::StatusOr<std::map<std::string, CameraModel>> ReadInteriorParams(const std::string& path);

// Exterior parameters. `crs` overrides / supplies the world CRS: xyz_opk reads the sidecar .prj
// when `crs` is empty; lla_rpy and OpenSfM pick the UTM zone of the mean position when empty.
// CSV files may be comma or whitespace separated with quoted fields, header required.
absl::StatusOr<std::vector<PosedFrame>> ReadExteriorCsv(const std::string& path,
                                                        const std::string& crs);
absl::StatusOr<std::vector<PosedFrame>> ReadOpenSfmShots(const std::string& path,
                                                         const std::string& crs);
// Either of the above by extension (.json -> OpenSfM).
absl::StatusOr<std::vector<PosedFrame>> ReadExteriorParams(const std::string& path,
                                                           const std::string& crs);

// world_from_cam of a camera at WGS84 (lat, lon, h) with orthority roll/pitch/yaw (degrees), in
// the projected `crs` (z = h passed through).
absl::StatusOr<Rigid3d> WorldFromCamLlaRpy(const GeodeticPoint& lla, double roll_deg,
                                           double pitch_deg, double yaw_deg,
                                           const std::string& crs);

// Rotation taking world-CRS (grid) axes to ENU axes at `point_in_world` (grid convergence;
// z stays up), and the camera pose in a map's ENU frame: position through PROJ + `frame`, the
// height `point.z + height_offset_m` taken as WGS84 ellipsoidal (offset: geoid undulation when
// world z is orthometric).
absl::StatusOr<Eigen::Matrix3d> EnuFromWorldAxes(const std::string& crs,
                                                 const Eigen::Vector3d& point_in_world);
absl::StatusOr<Rigid3d> EnuFromCam(const PosedFrame& frame_pose, const LocalFrame& frame,
                                   double height_offset_m);
// WGS84 point of a world-CRS point (height = z + height_offset_m).
absl::StatusOr<GeodeticPoint> WorldToGeodetic(const std::string& crs, const Eigen::Vector3d& xyz,
                                              double height_offset_m);

// "EPSG:326zz" / "EPSG:327zz" of the UTM zone holding (lat, lon).
std::string UtmCrsFor(double latitude_deg, double longitude_deg);

}  // namespace geoloc
