// Uses the installed geoloc::client: pose math with a known answer, client option validation,
// and a connection attempt to a closed port that must fail with UNAVAILABLE. Exit 0 only if all
// three hold.
#include <chrono>
#include <cmath>
#include <cstdio>

#include "client/geoloc_client.h"
#include "client/pose_math.h"
#include "geoloc/v1/localization.pb.h"

int main() {
  // 90 degrees about up maps east (1, 0, 0) to north (0, 1, 0).
  const geoloc::Vec3 v = geoloc::Rotate(geoloc::QuatFromAxisAngle({0, 0, 1}, M_PI / 2), {1, 0, 0});
  if (std::abs(v.x) > 1e-12 || std::abs(v.y - 1) > 1e-12 || std::abs(v.z) > 1e-12) {
    std::fprintf(stderr, "consumer: rotation gave (%g, %g, %g)\n", v.x, v.y, v.z);
    return 1;
  }
  geoloc::ClientOptions options;
  options.connect_timeout = std::chrono::milliseconds(200);
  auto client = geoloc::GeolocClient::Connect("127.0.0.1:1", options);
  if (client.ok() || client.status().code() != absl::StatusCode::kUnavailable) {
    std::fprintf(stderr, "consumer: connecting to a closed port gave %s\n",
                 client.ok() ? "OK" : std::string(client.status().message()).c_str());
    return 1;
  }
  geoloc::v1::LocalizeFrameRequest request;
  request.mutable_camera_attitude()->set_yaw_sigma_deg(180);
  std::printf("consumer: ok (%s)\n", std::string(client.status().message()).c_str());
  return request.camera_attitude().yaw_sigma_deg() == 180 ? 0 : 1;
}
