#include "tools/posed_frame.h"

#include <cstdio>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

namespace geoloc {
namespace {

std::string WriteTemp(const std::string& name, const std::string& text) {
  const std::string path = (std::filesystem::temp_directory_path() / name).string();
  std::ofstream(path) << text;
  return path;
}

double AngleDeg(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  return a.angularDistance(b) * 180 / M_PI;
}

TEST(PosedFrame, OpkRoundTrip) {
  const Eigen::Vector3d opk(-0.349, 0.298, -179.087);
  const Eigen::Vector3d back = OpkDeg(WorldFromPatb(opk.x(), opk.y(), opk.z()));
  EXPECT_NEAR((back - opk).norm(), 0, 1e-9);
}

// orthority's own conversion of the ODM OpenSfM shot 100_0005_0142 (io/odm_xyz_opk.csv:
// 292710.217 2731048.771 186.446, opk 28.831 0.94 1.782) must come out of ReadOpenSfmShots.
TEST(PosedFrame, OpenSfmShotMatchesOrthorityConversion) {
  const std::string path = WriteTemp("geoloc_posed_frame_rec.json", R"([{
    "cameras": {"v2 dji fc6310r 5472 3648 brown 0.6666": {"projection_type": "brown",
      "width": 1368, "height": 912, "focal_x": 0.6664614123723713, "focal_y": 0.6664614123723713,
      "c_x": -0.0015460447606643697, "c_y": 0.004751874732641298, "k1": -0.2640629100413887,
      "k2": 0.10188934223670705, "p1": 0.0007345906274317972, "p2": 0.0002595206713083041,
      "k3": -0.02581956399353581}},
    "shots": {"100_0005_0142": {"rotation": [2.6377883686995003, 0.04659603116816312,
      -0.011098950252461201], "translation": [-74.05929513354764, -17.729274677054462,
      222.56652676404326], "camera": "v2 dji fc6310r 5472 3648 brown 0.6666"}},
    "reference_lla": {"latitude": 24.680944366323203, "longitude": 120.9505624780138,
      "altitude": 0.0}}])");
  auto frames = ReadOpenSfmShots(path, "");
  ASSERT_TRUE(frames.ok()) << frames.status();
  ASSERT_EQ(frames->size(), 1u);
  const PosedFrame& f = (*frames)[0];
  EXPECT_EQ(f.name, "100_0005_0142");
  EXPECT_EQ(f.world_crs, "EPSG:32651");
  EXPECT_NEAR(f.world_from_cam.translation.x(), 292710.217, 0.01);
  EXPECT_NEAR(f.world_from_cam.translation.y(), 2731048.771, 0.01);
  EXPECT_NEAR(f.world_from_cam.translation.z(), 186.446, 0.01);
  const Eigen::Vector3d opk =
      OpkDeg(f.world_from_cam.rotation.toRotationMatrix() * PatbFromCv());
  EXPECT_NEAR(opk.x(), 28.831, 0.01);
  EXPECT_NEAR(opk.y(), 0.94, 0.01);
  EXPECT_NEAR(opk.z(), 1.782, 0.01);

  auto cameras = ReadInteriorParams(path);
  ASSERT_TRUE(cameras.ok()) << cameras.status();
  const CameraModel& c = cameras->at("dji fc6310r 5472 3648 brown 0.6666");
  EXPECT_NEAR(c.K(0, 0), 0.6664614123723713 * 1368, 1e-9);
  EXPECT_NEAR(c.K(0, 2), 683.5 - 0.0015460447606643697 * 1368, 1e-9);
  EXPECT_NEAR(c.K(1, 2), 455.5 + 0.004751874732641298 * 1368, 1e-9);
  ASSERT_EQ(c.dist.total(), 5u);
  EXPECT_DOUBLE_EQ(c.dist.at<double>(4), -0.02581956399353581);
}

// The same camera given as EXIF lla + gimbal rpy (io/odm_lla_rpy.csv) and as SfM xyz + opk
// (io/odm_xyz_opk.csv): different sources (GPS/gimbal vs SfM) of one pose, so they agree to a
// few metres and degrees; a wrong angle convention would be tens of degrees off.
TEST(PosedFrame, LlaRpyAgreesWithXyzOpk) {
  const std::string rpy = WriteTemp("geoloc_posed_frame_rpy.csv",
      "filename latitude longitude altitude roll pitch yaw camera other\n"
      "100_0005_0142.tif 24.67986947 120.95135295 186.44 0.0 30.0 -2.1 \"dji fc6310r\" x\n"
      "100_0005_0140.tif 24.67974247 120.95147418 186.51 0.0 30.0 -90.3 \"dji fc6310r\" x\n");
  const std::string opk = WriteTemp("geoloc_posed_frame_opk.csv",
      "'filename' 'x' 'y' 'z' 'omega' 'phi' 'kappa' 'camera'\n"
      "'100_0005_0142' 292710.217 2731048.771 186.446 28.831 0.94 1.782 'dji fc6310r'\n"
      "'100_0005_0140' 292722.239 2731034.5 186.505 -0.798 29.064 90.031 'dji fc6310r'\n");
  auto a = ReadExteriorCsv(rpy, "");
  auto b = ReadExteriorCsv(opk, "EPSG:32651");
  ASSERT_TRUE(a.ok()) << a.status();
  ASSERT_TRUE(b.ok()) << b.status();
  ASSERT_EQ(a->size(), 2u);
  ASSERT_EQ(b->size(), 2u);
  EXPECT_EQ((*a)[0].world_crs, "EPSG:32651");
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ((*a)[i].name, (*b)[i].name);
    EXPECT_LT(((*a)[i].world_from_cam.translation - (*b)[i].world_from_cam.translation).norm(), 5);
    EXPECT_LT(AngleDeg((*a)[i].world_from_cam.rotation, (*b)[i].world_from_cam.rotation), 4)
        << (*a)[i].name;
  }
  // 30 degrees off nadir, as the README says.
  const Eigen::Vector3d axis = (*a)[0].world_from_cam.rotation * Eigen::Vector3d::UnitZ();
  EXPECT_NEAR(std::acos(-axis.z()) * 180 / M_PI, 30, 1e-6);
}

TEST(PosedFrame, NgiLegacyConfigCamera) {
  const std::string path = WriteTemp("geoloc_posed_frame_config.yaml",
                                     "camera:\n  name: Integraph DMC\n  type: pinhole\n"
                                     "  im_size: [ 640, 1152 ]\n  focal_len: 120.\n"
                                     "  sensor_size: [ 92.160, 165.888 ]\n  cx: 0.\n  cy: 0.\n");
  auto cameras = ReadInteriorParams(path);
  ASSERT_TRUE(cameras.ok()) << cameras.status();
  const CameraModel& c = cameras->at("Integraph DMC");
  EXPECT_NEAR(c.K(0, 0), 120 * 640 / 92.16, 1e-9);
  EXPECT_NEAR(c.K(1, 1), 120 * 1152 / 165.888, 1e-9);
  EXPECT_DOUBLE_EQ(c.K(0, 2), 319.5);
  EXPECT_TRUE(c.dist.empty());
}

TEST(PosedFrame, BadInputIsAClearError) {
  const std::string path = WriteTemp("geoloc_posed_frame_bad.csv", "filename,x,y,z\na,1,2,3\n");
  auto frames = ReadExteriorCsv(path, "EPSG:32651");
  ASSERT_FALSE(frames.ok());
  EXPECT_NE(frames.status().message().find("omega/phi/kappa"), std::string::npos);
  const std::string nan = WriteTemp("geoloc_posed_frame_nan.csv",
                                    "filename,x,y,z,omega,phi,kappa\na,1,zz,3,0,0,0\n");
  auto bad = ReadExteriorCsv(nan, "EPSG:32651");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("bad y"), std::string::npos);
  EXPECT_FALSE(ReadInteriorParams("/nonexistent/cameras.yaml").ok());
}

}  // namespace
}  // namespace geoloc
