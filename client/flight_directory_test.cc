// Flight directory reader on small fake directories written to a temp dir (the JPEG bytes
// are arbitrary: the reader does not decode them), and its file:line errors.
#include "client/flight_directory.h"

#include <filesystem>
#include <fstream>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace geoloc {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

class FlightDirectoryTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::path(::testing::TempDir()) /
            ("flight_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(root_);
    fs::create_directories(root_ / "frames");
    Write("camera.yaml", "width: 640\nheight: 480\nfx: 500\nfy: 500\ncx: 320\ncy: 240\n");
    Write("vo.csv",
          "# t tx ty tz qx qy qz qw\n"
          "100.0 0 0 0 0 0 0 1\n"
          "100.5 1 0 0 0 0 0.7071068 0.7071068\n"
          "101.0 2 0.5 0 0 0 0 1 3\n");
    // Written out of order: the reader sorts by name.
    Write("frames/000002.jpg", "jpeg-2");
    Write("frames/000000.jpg", "jpeg-0");
    Write("frames/000001.JPG", "jpeg-1");
    Write("frames/notes.txt", "ignored");
  }
  void TearDown() override { fs::remove_all(root_); }

  void Write(const std::string& name, const std::string& text) {
    std::ofstream(root_ / name, std::ios::binary) << text;
  }
  absl::StatusOr<FlightDirectory> Read() { return ReadFlightDirectory(root_.string()); }
  std::string ErrorOf() { return std::string(Read().status().message()); }

  fs::path root_;
};

TEST_F(FlightDirectoryTest, ReadsMinimalDirectory) {
  absl::StatusOr<FlightDirectory> f = Read();
  ASSERT_TRUE(f.ok()) << f.status();
  EXPECT_EQ(f->camera.width_px(), 640u);
  ASSERT_EQ(f->frames.size(), 3u);
  EXPECT_THAT(f->frames[0].image_path, HasSubstr("000000.jpg"));
  EXPECT_THAT(f->frames[1].image_path, HasSubstr("000001.JPG"));
  const v1::Keyframe& k1 = f->frames[1].keyframe;
  EXPECT_EQ(k1.seq(), 2u);
  EXPECT_DOUBLE_EQ(k1.timestamp_s(), 100.5);
  EXPECT_DOUBLE_EQ(k1.vo_from_cam().translation().x(), 1);
  EXPECT_NEAR(k1.vo_from_cam().rotation().w(), std::sqrt(0.5), 1e-7);
  EXPECT_NEAR(k1.vo_from_cam().rotation().z(), std::sqrt(0.5), 1e-7);
  EXPECT_EQ(f->frames[0].keyframe.vo_segment(), 0u);
  EXPECT_EQ(f->frames[2].keyframe.vo_segment(), 3u);
  EXPECT_FALSE(k1.has_gnss());
  absl::StatusOr<v1::Keyframe> loaded = LoadKeyframe(f->frames[2]);
  ASSERT_TRUE(loaded.ok());
  EXPECT_EQ(loaded->jpeg(), "jpeg-2");
  EXPECT_EQ(loaded->seq(), 3u);
}

TEST_F(FlightDirectoryTest, AttachesOptionalFilesByTime) {
  Write("gnss.csv",
        "t,latitude_deg,longitude_deg,height_m,horizontal_sigma_m,vertical_sigma_m\n"
        "100.0004,47.1,8.2,510.5,15,25\n"
        "100.0001,47.2,8.3,511,5,8\n"   // nearer to t=100.0: wins
        "100.25,47.0,8.0,500,5,8\n");   // matches nothing
  Write("attitude.csv", "t, roll_deg, pitch_deg, yaw_deg, sigma_deg\n100.5,1,-2,-30,3\n");
  Write("detections.csv",
        "t,track_id,class_name,x_min,y_min,x_max,y_max,score\n"
        "101.0,4,car,10,20,30,40,0.9\n101.0,5,person,1,2,3,4,0.5\n");
  Write("map_points.csv", "t,point_id,x,y,z,u,v\n100.0,77,1.5,2.5,-3,320.5,100\n");
  absl::StatusOr<FlightDirectory> f = Read();
  ASSERT_TRUE(f.ok()) << f.status();
  const v1::Keyframe& k0 = f->frames[0].keyframe;
  ASSERT_TRUE(k0.has_gnss());
  EXPECT_DOUBLE_EQ(k0.gnss().position().latitude_deg(), 47.2);
  EXPECT_DOUBLE_EQ(k0.gnss().horizontal_sigma_m(), 5);
  ASSERT_EQ(k0.map_points_size(), 1);
  EXPECT_EQ(k0.map_points(0).point_id(), 77u);
  EXPECT_DOUBLE_EQ(k0.map_points(0).point_in_vo().z(), -3);
  const v1::Keyframe& k1 = f->frames[1].keyframe;
  ASSERT_TRUE(k1.has_attitude());
  EXPECT_DOUBLE_EQ(k1.attitude().yaw_deg(), 330);  // wrapped into [0, 360)
  EXPECT_DOUBLE_EQ(k1.attitude().pitch_deg(), -2);
  const v1::Keyframe& k2 = f->frames[2].keyframe;
  ASSERT_EQ(k2.detections_size(), 2);
  EXPECT_EQ(k2.detections(1).class_name(), "person");
  EXPECT_EQ(k2.detections(0).track_id(), 4u);
  EXPECT_FLOAT_EQ(k2.detections(0).score(), 0.9f);
  EXPECT_EQ(f->unmatched_rows.at("gnss.csv"), 1);
  EXPECT_EQ(f->unmatched_rows.count("detections.csv"), 0u);
}

TEST_F(FlightDirectoryTest, ReadsCameraAttitudeAndMount) {
  Write("camera_attitude.csv",
        "t,roll_deg,pitch_deg,yaw_deg,tilt_sigma_deg,yaw_sigma_deg\n100.5,0.5,-89,-90,1,180\n");
  Write("camera_mount.csv", "qw,qx,qy,qz\n0.7071068,0,0.7071068,0\n");
  absl::StatusOr<FlightDirectory> f = Read();
  ASSERT_TRUE(f.ok()) << f.status();
  EXPECT_FALSE(f->frames[0].keyframe.has_camera_attitude());
  const v1::Keyframe& k1 = f->frames[1].keyframe;
  ASSERT_TRUE(k1.has_camera_attitude());
  EXPECT_DOUBLE_EQ(k1.camera_attitude().pitch_deg(), -89);
  EXPECT_DOUBLE_EQ(k1.camera_attitude().yaw_deg(), 270);  // wrapped into [0, 360)
  EXPECT_DOUBLE_EQ(k1.camera_attitude().tilt_sigma_deg(), 1);
  EXPECT_DOUBLE_EQ(k1.camera_attitude().yaw_sigma_deg(), 180);
  ASSERT_TRUE(f->body_from_cam.has_value());
  EXPECT_NEAR(f->body_from_cam->w(), std::sqrt(0.5), 1e-9);  // normalised on read
  EXPECT_NEAR(f->body_from_cam->y(), std::sqrt(0.5), 1e-9);

  Write("camera_mount.csv", "qw,qx,qy,qz\n2,0,0,0\n");
  EXPECT_THAT(ErrorOf(), HasSubstr("camera_mount.csv:2: quaternion norm 2 is not 1"));
  Write("camera_mount.csv", "qw,qx,qy,qz\n1,0,0,0\n1,0,0,0\n");
  EXPECT_THAT(ErrorOf(), HasSubstr("expected exactly one data row, got 2"));
  fs::remove(root_ / "camera_mount.csv");
  Write("camera_attitude.csv",
        "t,roll_deg,pitch_deg,yaw_deg,tilt_sigma_deg,yaw_sigma_deg\n100.5,0,-89,0,0,10\n");
  EXPECT_THAT(ErrorOf(), HasSubstr("camera_attitude.csv:2: sigmas must be > 0"));
}

TEST_F(FlightDirectoryTest, OptionalFilesAreRfc4180WithColumnsByName) {
  // Columns reordered, an extra column, CRLF line ends, a quoted class name holding a comma
  // and a quote, and a '#' comment line.
  Write("detections.csv",
        "score,t,x_min,y_min,x_max,y_max,class_name,track_id,note\r\n"
        "# operator note\r\n"
        "0.75,101.0,10,20,30,40,\"truck, \"\"big\"\"\",9,\"seen twice\nby the pilot\"\r\n");
  absl::StatusOr<FlightDirectory> f = Read();
  ASSERT_TRUE(f.ok()) << f.status();
  const v1::Keyframe& k2 = f->frames[2].keyframe;
  ASSERT_EQ(k2.detections_size(), 1);
  EXPECT_EQ(k2.detections(0).class_name(), "truck, \"big\"");
  EXPECT_EQ(k2.detections(0).track_id(), 9u);
  EXPECT_FLOAT_EQ(k2.detections(0).x_max_px(), 30.f);
  EXPECT_FLOAT_EQ(k2.detections(0).score(), 0.75f);
  Write("detections.csv",
        "t,track_id,class_name,x_min,y_min,x_max,y_max,score\n"
        "101.0,4,\"unterminated,1,2,3,4,0.9\n");
  EXPECT_THAT(ErrorOf(), HasSubstr("detections.csv:2: quoted field is never closed"));
}

TEST_F(FlightDirectoryTest, CountMismatchIsAnError) {
  Write("frames/000003.jpg", "extra");
  EXPECT_THAT(ErrorOf(), HasSubstr("has 4 JPEG files but"));
  EXPECT_THAT(ErrorOf(), HasSubstr("has 3 poses"));
}

TEST_F(FlightDirectoryTest, MissingRequiredFiles) {
  fs::remove(root_ / "vo.csv");
  EXPECT_EQ(Read().status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(ErrorOf(), HasSubstr("vo.csv: no such file"));
  fs::remove_all(root_ / "frames");
  Write("vo.csv", "1 0 0 0 0 0 0 1\n");
  EXPECT_THAT(ErrorOf(), HasSubstr("frames: no such directory"));
  EXPECT_EQ(ReadFlightDirectory((root_ / "nope").string()).status().code(),
            absl::StatusCode::kNotFound);
}

TEST_F(FlightDirectoryTest, MalformedVoLines) {
  Write("vo.csv", "# header\n100 0 0 0 0 0 0 1\n100.5 1 0 0 0 0\n101 0 0 0 0 0 0 1\n");
  EXPECT_THAT(ErrorOf(), HasSubstr("vo.csv:3: expected 8 to 9 whitespace-separated columns, got 6"));
  Write("vo.csv", "100 0 0 0 0 0 0 1\n100.5 1 nan 0 0 0 0 1\n101 0 0 0 0 0 0 1\n");
  EXPECT_THAT(ErrorOf(), HasSubstr("vo.csv:2: column ty: 'nan' is not a finite number"));
  Write("vo.csv", "100 0 0 0 0 0 0 1\n100 1 0 0 0 0 0 1\n101 0 0 0 0 0 0 1\n");
  EXPECT_THAT(ErrorOf(), HasSubstr("vo.csv:2: t 100 not after"));
  Write("vo.csv", "100 0 0 0 0 0 0 1\n100.5 1 0 0 0 0 0 2\n101 0 0 0 0 0 0 1\n");
  EXPECT_THAT(ErrorOf(), HasSubstr("vo.csv:2: quaternion norm 2"));
  Write("vo.csv", "100 0 0 0 0 0 0 1\n100.5 1 0 0 0 0 0 1 -1\n101 0 0 0 0 0 0 1\n");
  EXPECT_THAT(ErrorOf(), HasSubstr("vo.csv:2: column segment: '-1' is not a non-negative integer"));
  Write("vo.csv", "# nothing\n");
  EXPECT_THAT(ErrorOf(), HasSubstr("no poses"));
}

TEST_F(FlightDirectoryTest, MalformedOptionalFiles) {
  Write("gnss.csv", "t,lat,lon,h,hs,vs\n100,47,8,500,5,5\n");
  EXPECT_THAT(ErrorOf(), HasSubstr("gnss.csv:1: expected header 't,latitude_deg,"));
  Write("gnss.csv",
        "t,latitude_deg,longitude_deg,height_m,horizontal_sigma_m,vertical_sigma_m\n"
        "\n# comment\n100,47,8,500,5\n");
  EXPECT_THAT(ErrorOf(), HasSubstr("gnss.csv:4: expected 6 columns, got 5"));
  Write("gnss.csv",
        "t,latitude_deg,longitude_deg,height_m,horizontal_sigma_m,vertical_sigma_m\n"
        "100,97,8,500,5,5\n");
  EXPECT_THAT(ErrorOf(), HasSubstr("gnss.csv:2: latitude_deg outside [-90, 90]"));
  Write("gnss.csv",
        "t,latitude_deg,longitude_deg,height_m,horizontal_sigma_m,vertical_sigma_m\n"
        "555,47,8,500,0,5\n");  // unmatched rows are still validated
  EXPECT_THAT(ErrorOf(), HasSubstr("gnss.csv:2: sigmas must be > 0"));
  fs::remove(root_ / "gnss.csv");
  Write("attitude.csv", "t,roll_deg,pitch_deg,yaw_deg,sigma_deg\n100,0,0,inf,1\n");
  EXPECT_THAT(ErrorOf(), HasSubstr("attitude.csv:2: column yaw_deg: 'inf' is not a finite"));
  fs::remove(root_ / "attitude.csv");
  Write("detections.csv",
        "t,track_id,class_name,x_min,y_min,x_max,y_max,score\n100,1,car,30,20,10,40,0.5\n");
  EXPECT_THAT(ErrorOf(), HasSubstr("detections.csv:2: box has min > max"));
  Write("detections.csv",
        "t,track_id,class_name,x_min,y_min,x_max,y_max,score\n100,x,car,1,2,3,4,0.5\n");
  EXPECT_THAT(ErrorOf(), HasSubstr("detections.csv:2: column track_id"));
  Write("detections.csv", "t,track_id,class_name,x_min,y_min,x_max,y_max,score\n");
  fs::remove(root_ / "detections.csv");
  Write("map_points.csv", "t,point_id,x,y,z,u,v\n100,1,2,3,4,5\n");
  EXPECT_THAT(ErrorOf(), HasSubstr("map_points.csv:2: expected 7 columns, got 6"));
  Write("map_points.csv", "");
  EXPECT_THAT(ErrorOf(), HasSubstr("map_points.csv: empty file"));
}

TEST_F(FlightDirectoryTest, EmptyJpegFailsAtLoad) {
  Write("frames/000001.JPG", "");
  absl::StatusOr<FlightDirectory> f = Read();
  ASSERT_TRUE(f.ok());
  EXPECT_THAT(LoadKeyframe(f->frames[1]).status().message(), HasSubstr("empty file"));
}

}  // namespace
}  // namespace geoloc
