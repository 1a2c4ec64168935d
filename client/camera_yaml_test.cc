// camera.yaml on yaml-cpp: the geoloc layout (line form, flow and block lists, flow map), ROS
// camera_info, and errors naming file and line for missing, unknown and ill-typed keys.
#include "client/camera_yaml.h"

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace geoloc {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

std::vector<double> Distortion(const v1::CameraIntrinsics& c) {
  return {c.distortion().begin(), c.distortion().end()};
}

TEST(CameraYamlTest, ParsesFullFile) {
  absl::StatusOr<v1::CameraIntrinsics> c = ParseCameraYaml(
      "# camera of drone 7\n"
      "model: pinhole\n"
      "width: 1920\r\n"
      "height: 1080   # pixels\n"
      "\n"
      "fx: 1400.5\nfy: 1401\ncx: 960.25\ncy: 540\n"
      "distortion: [-0.1, 0.02, 0.001, -0.002, 0.0]\n",
      "camera.yaml");
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_EQ(c->width_px(), 1920u);
  EXPECT_EQ(c->height_px(), 1080u);
  EXPECT_DOUBLE_EQ(c->fx_px(), 1400.5);
  EXPECT_DOUBLE_EQ(c->fy_px(), 1401);
  EXPECT_DOUBLE_EQ(c->cx_px(), 960.25);
  EXPECT_DOUBLE_EQ(c->cy_px(), 540);
  EXPECT_THAT(Distortion(*c), ElementsAre(-0.1, 0.02, 0.001, -0.002, 0.0));
}

TEST(CameraYamlTest, DistortionIsOptional) {
  absl::StatusOr<v1::CameraIntrinsics> c =
      ParseCameraYaml("width: 640\nheight: 480\nfx: 500\nfy: 500\ncx: 320\ncy: 240\n", "c.yaml");
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_EQ(c->distortion_size(), 0);
}

TEST(CameraYamlTest, BlockListFlowMapAndDocumentMarkers) {
  // The block list the hand parser rejected, a document start marker and quoted numbers.
  absl::StatusOr<v1::CameraIntrinsics> block = ParseCameraYaml(
      "---\nwidth: 640\nheight: 480\nfx: 500\nfy: '501'\ncx: 320\ncy: 240\n"
      "distortion:\n  - 0.1\n  - -0.05\n  - 0\n  - 0\n...\n",
      "c.yaml");
  ASSERT_TRUE(block.ok()) << block.status();
  EXPECT_DOUBLE_EQ(block->fy_px(), 501);
  EXPECT_THAT(Distortion(*block), ElementsAre(0.1, -0.05, 0, 0));
  absl::StatusOr<v1::CameraIntrinsics> flow = ParseCameraYaml(
      "{width: 640, height: 480, fx: 5.0e2, fy: 500, cx: 320, cy: 240,\n"
      " distortion: [1, 2, 3, 4, 5, 6, 7, 8]}\n",
      "c.yaml");
  ASSERT_TRUE(flow.ok()) << flow.status();
  EXPECT_DOUBLE_EQ(flow->fx_px(), 500);
  EXPECT_EQ(flow->distortion_size(), 8);
  EXPECT_DOUBLE_EQ(flow->distortion(7), 8);
}

// camera_calibration's ost.yaml for a 640x480 camera (values as written by ROS).
const char kRosCameraInfo[] =
    "image_width: 640\n"
    "image_height: 480\n"
    "camera_name: narrow_stereo\n"
    "camera_matrix:\n"
    "  rows: 3\n"
    "  cols: 3\n"
    "  data: [503.5, 0, 318.25, 0, 502.75, 241.5, 0, 0, 1]\n"
    "distortion_model: plumb_bob\n"
    "distortion_coefficients:\n"
    "  rows: 1\n"
    "  cols: 5\n"
    "  data: [-0.28, 0.07, 0.001, -0.0005, 0]\n"
    "rectification_matrix:\n"
    "  rows: 3\n"
    "  cols: 3\n"
    "  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n"
    "projection_matrix:\n"
    "  rows: 3\n"
    "  cols: 4\n"
    "  data: [420.1, 0, 320.5, 0, 0, 450.2, 240.5, 0, 0, 0, 1, 0]\n";

TEST(CameraYamlTest, AcceptsRosCameraInfo) {
  absl::StatusOr<v1::CameraIntrinsics> c = ParseCameraYaml(kRosCameraInfo, "ost.yaml");
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_EQ(c->width_px(), 640u);
  EXPECT_EQ(c->height_px(), 480u);
  EXPECT_DOUBLE_EQ(c->fx_px(), 503.5);
  EXPECT_DOUBLE_EQ(c->fy_px(), 502.75);
  EXPECT_DOUBLE_EQ(c->cx_px(), 318.25);
  EXPECT_DOUBLE_EQ(c->cy_px(), 241.5);
  EXPECT_THAT(Distortion(*c), ElementsAre(-0.28, 0.07, 0.001, -0.0005, 0));
  // rational_polynomial: 8 coefficients; no distortion at all is a plain pinhole.
  absl::StatusOr<v1::CameraIntrinsics> rational = ParseCameraYaml(
      "image_width: 640\nimage_height: 480\n"
      "camera_matrix: {rows: 3, cols: 3, data: [500, 0, 320, 0, 500, 240, 0, 0, 1]}\n"
      "distortion_model: rational_polynomial\n"
      "distortion_coefficients: {rows: 1, cols: 8, data: [1, 2, 3, 4, 5, 6, 7, 8]}\n",
      "ost.yaml");
  ASSERT_TRUE(rational.ok()) << rational.status();
  EXPECT_EQ(rational->distortion_size(), 8);
  absl::StatusOr<v1::CameraIntrinsics> plain = ParseCameraYaml(
      "image_width: 64\nimage_height: 48\n"
      "camera_matrix: {data: [50, 0, 32, 0, 50, 24, 0, 0, 1]}\n",
      "ost.yaml");
  ASSERT_TRUE(plain.ok()) << plain.status();
  EXPECT_EQ(plain->distortion_size(), 0);
}

absl::Status Error(const std::string& text) { return ParseCameraYaml(text, "cam.yaml").status(); }
std::string Message(const std::string& text) { return std::string(Error(text).message()); }

TEST(CameraYamlTest, ErrorsNameTheLine) {
  const std::string base = "width: 640\nheight: 480\nfx: 500\nfy: 500\ncx: 320\ncy: 240\n";
  EXPECT_THAT(Message(base + "distortion [1, 2, 3, 4]\n"),
              HasSubstr("cam.yaml:7: unknown key 'distortion [1, 2, 3, 4]'"));
  EXPECT_THAT(Message(base + "distortion: [1, 2\n"), HasSubstr("cam.yaml:8: YAML syntax error"));
  EXPECT_THAT(Message("width: 640\n  height: 480\n"), HasSubstr("cam.yaml:2: YAML syntax error"));
  EXPECT_THAT(Message(base + "distortion: 1, 2, 3, 4\n"),
              HasSubstr("cam.yaml:7: distortion must be a list"));
  EXPECT_THAT(Message(base + "distortion: [1, x, 3, 4]\n"),
              HasSubstr("cam.yaml:7: distortion: 'x' is not a finite number"));
  EXPECT_THAT(Message(base + "distortion:\n  - 1\n  - [2]\n"),
              HasSubstr("cam.yaml:9: key 'distortion' must be a number"));
  EXPECT_THAT(Message(base + "fx: 600\n"), HasSubstr("cam.yaml:7: duplicate key 'fx'"));
  EXPECT_THAT(Message(base + "focal: 600\n"), HasSubstr("cam.yaml:7: unknown key 'focal'"));
  EXPECT_THAT(Message("width: 640\nheight: -480\n"),
              HasSubstr("cam.yaml:2: height: '-480' is not a positive integer"));
  EXPECT_THAT(Message("width: 640.5\nheight: 480\n"),
              HasSubstr("cam.yaml:1: width: '640.5' is not a positive integer"));
  EXPECT_THAT(Message("width: 640\nheight: 480\nfx: nan\nfy: 1\ncx: 1\ncy: 1\n"),
              HasSubstr("cam.yaml:3: fx: 'nan' is not a finite number"));
  EXPECT_THAT(Message("width: 640\nheight: 480\nfx: [500]\nfy: 1\ncx: 1\ncy: 1\n"),
              HasSubstr("cam.yaml:3: key 'fx' must be a number"));
  EXPECT_THAT(Message("width: 640\nheight: 480\nfx:\nfy: 1\ncx: 1\ncy: 1\n"),
              HasSubstr("cam.yaml:3: key 'fx' has no value"));
  EXPECT_THAT(Message("model: fisheye\n"), HasSubstr("cam.yaml:1: only 'model: pinhole'"));
  EXPECT_THAT(Message("[640, 480]\n"), HasSubstr("cam.yaml: expected a mapping"));
  EXPECT_THAT(Message(""), HasSubstr("cam.yaml: expected a mapping"));
}

TEST(CameraYamlTest, RosErrors) {
  const std::string size = "image_width: 640\nimage_height: 480\n";
  EXPECT_THAT(Message(size), HasSubstr("cam.yaml: missing key 'camera_matrix'"));
  EXPECT_THAT(Message("camera_matrix: {data: [1, 0, 1, 0, 1, 1, 0, 0, 1]}\n"),
              HasSubstr("missing key 'image_width'"));
  EXPECT_THAT(Message(size + "camera_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 0, 1]\n"),
              HasSubstr("cam.yaml:6: camera_matrix.data must have 9 values, got 3"));
  EXPECT_THAT(Message(size + "camera_matrix:\n  rows: 2\n  data: [1, 0, 1, 0, 1, 1, 0, 0, 1]\n"),
              HasSubstr("cam.yaml:4: camera_matrix.rows must be 3, got 2"));
  EXPECT_THAT(Message(size + "camera_matrix: {data: [500, 2, 320, 0, 500, 240, 0, 0, 1]}\n"),
              HasSubstr("cam.yaml:3: camera_matrix must be [fx, 0, cx, 0, fy, cy, 0, 0, 1]"));
  EXPECT_THAT(Message(size + "camera_matrix: [500, 0, 320, 0, 500, 240, 0, 0, 1]\n"),
              HasSubstr("cam.yaml:3: camera_matrix must be a mapping"));
  const std::string k = size + "camera_matrix: {data: [500, 0, 320, 0, 500, 240, 0, 0, 1]}\n";
  EXPECT_THAT(Message(k + "distortion_model: equidistant\n"
                          "distortion_coefficients: {data: [0.1, 0, 0, 0]}\n"),
              HasSubstr("cam.yaml:4: distortion_model 'equidistant' is not supported"));
  EXPECT_THAT(Message(k + "distortion_model: plumb_bob\n"
                          "distortion_coefficients: {data: [0.1, 0, 0, 0]}\n"),
              HasSubstr("cam.yaml:5: distortion_model plumb_bob needs 5"));
  EXPECT_THAT(Message(k + "width: 640\n"), HasSubstr("cam.yaml:4: unknown key 'width'"));
  EXPECT_THAT(Message(k + "image_width: 320\n"),
              HasSubstr("cam.yaml:4: duplicate key 'image_width'"));
}

TEST(CameraYamlTest, MissingKeysAndRanges) {
  EXPECT_THAT(Message("width: 640\nheight: 480\nfx: 500\nfy: 500\ncx: 320\n"),
              HasSubstr("cam.yaml: missing key 'cy'"));
  EXPECT_THAT(Message("width: 640\nheight: 480\nfx: 0\nfy: 500\ncx: 320\ncy: 240\n"),
              HasSubstr("fx must be in"));
  EXPECT_THAT(Message("width: 640\nheight: 480\nfx: 5\nfy: 500\ncx: 700\ncy: 240\n"),
              HasSubstr("cx must be within"));
  EXPECT_THAT(
      Message("width: 640\nheight: 480\nfx: 5\nfy: 5\ncx: 3\ncy: 2\ndistortion: [1, 2, 3]\n"),
      HasSubstr("0, 4, 5 or 8 coefficients, got 3"));
  EXPECT_EQ(ReadCameraYaml("/nonexistent/camera.yaml").status().code(),
            absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace geoloc
