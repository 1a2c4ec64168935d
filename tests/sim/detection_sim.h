// Object detector + tracker model (what YOLO + DeepSORT would give): boxes of the vehicles
// visible in a frame (projected 3D box corners, clipped, occlusion-tested by ray casting) with
// pixel noise, misses, random false positives, and stable track ids (= vehicle id).
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "absl/status/status.h"
#include "common/geometry/rigid3.h"
#include "tests/sim/camera_model.h"
#include "tests/sim/random.h"
#include "tests/sim/scene.h"

namespace geoloc::sim {

struct DetectionOptions {
  double box_sigma_px = 2.0;
  double miss_probability = 0.1;
  double false_positives_per_frame = 0.05;
  double min_box_px = 8;
  absl::Status Validate() const;
};

struct Detection {
  int track_id = 0;
  std::string class_name;
  cv::Rect2d box;       // x_min, y_min, width, height in pixels
  double score = 0;
  int vehicle = -1;     // index into World::vehicles, -1 for false positives
};

// Detections in the frame of a camera at `enu_from_cam`; `visible` receives the indices of the
// vehicles that were visible (detected or missed). `next_false_id` numbers false positives.
std::vector<Detection> SimulateDetections(const Scene& scene, const CameraModel& camera,
                                          const Rigid3d& enu_from_cam, const DetectionOptions& o,
                                          Rng& rng, int* next_false_id, std::vector<int>* visible);

}  // namespace geoloc::sim
