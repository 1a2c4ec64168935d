// camera.yaml subset parser: a full file, optional keys, and errors with line numbers.
#include "client/camera_yaml.h"

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace geoloc {
namespace {

using ::testing::HasSubstr;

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
  EXPECT_DOUBLE_EQ(c->cx_px(), 960.25);
  ASSERT_EQ(c->distortion_size(), 5);
  EXPECT_DOUBLE_EQ(c->distortion(0), -0.1);
  EXPECT_DOUBLE_EQ(c->distortion(3), -0.002);
}

TEST(CameraYamlTest, DistortionIsOptional) {
  absl::StatusOr<v1::CameraIntrinsics> c =
      ParseCameraYaml("width: 640\nheight: 480\nfx: 500\nfy: 500\ncx: 320\ncy: 240\n", "c.yaml");
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_EQ(c->distortion_size(), 0);
}

absl::Status Error(const std::string& text) { return ParseCameraYaml(text, "cam.yaml").status(); }

TEST(CameraYamlTest, ErrorsNameTheLine) {
  const std::string base = "width: 640\nheight: 480\nfx: 500\nfy: 500\ncx: 320\ncy: 240\n";
  EXPECT_THAT(Error(base + "distortion [1, 2, 3, 4]\n").message(),
              HasSubstr("cam.yaml:7: expected 'key: value'"));
  EXPECT_THAT(Error(base + "distortion: 1, 2, 3, 4\n").message(), HasSubstr("cam.yaml:7:"));
  EXPECT_THAT(Error(base + "distortion: [1, x, 3, 4]\n").message(),
              HasSubstr("cam.yaml:7: column distortion: 'x' is not a finite number"));
  EXPECT_THAT(Error(base + "fx: 600\n").message(), HasSubstr("cam.yaml:7: duplicate key 'fx'"));
  EXPECT_THAT(Error(base + "focal: 600\n").message(), HasSubstr("cam.yaml:7: unknown key"));
  EXPECT_THAT(Error("width: 640\nheight: -480\n").message(), HasSubstr("cam.yaml:2: height"));
  EXPECT_THAT(Error("width: 640\nheight: 480\nfx: nan\n").message(),
              HasSubstr("cam.yaml:3: column fx: 'nan' is not a finite number"));
  EXPECT_THAT(Error("width: 640\nheight: 480\nfx:\n").message(),
              HasSubstr("cam.yaml:3: key 'fx' has no value"));
  EXPECT_THAT(Error("model: fisheye\n").message(), HasSubstr("cam.yaml:1: only 'model: pinhole'"));
}

TEST(CameraYamlTest, MissingKeysAndRanges) {
  EXPECT_THAT(Error("width: 640\nheight: 480\nfx: 500\nfy: 500\ncx: 320\n").message(),
              HasSubstr("missing key 'cy'"));
  EXPECT_THAT(Error("width: 640\nheight: 480\nfx: 0\nfy: 500\ncx: 320\ncy: 240\n").message(),
              HasSubstr("fx must be in"));
  EXPECT_THAT(Error("width: 640\nheight: 480\nfx: 5\nfy: 500\ncx: 700\ncy: 240\n").message(),
              HasSubstr("cx must be within"));
  EXPECT_THAT(
      Error("width: 640\nheight: 480\nfx: 5\nfy: 5\ncx: 3\ncy: 2\ndistortion: [1, 2, 3]\n")
          .message(),
      HasSubstr("0, 4, 5 or 8 coefficients, got 3"));
  EXPECT_EQ(ReadCameraYaml("/nonexistent/camera.yaml").status().code(),
            absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace geoloc
