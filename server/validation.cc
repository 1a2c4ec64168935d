// Validation of geoloc.v1 client messages.
#include "server/validation.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/geo/geodetic.h"
#include "common/image/jpeg_header.h"
#include "common/util/status_macros.h"

namespace geoloc {
namespace {

absl::Status Invalid(const std::string& message) { return absl::InvalidArgumentError(message); }

bool Finite(double v) { return std::isfinite(v); }

// A present value is finite; an absent one may be NaN (the protocol's "absent") but never
// +-inf, so no infinity is stored or echoed even in a field the engines ignore.
bool AltitudeValueOk(bool present, double v) { return present ? Finite(v) : !std::isinf(v); }

bool FiniteAltitude(const v1::AltitudeObservation& a) {
  return AltitudeValueOk(a.has_barometric(), a.barometric_height_m()) &&
         AltitudeValueOk(a.has_agl(), a.agl_m());
}

}  // namespace

absl::Status InputLimits::Validate() const {
  if (max_image_pixels < 1 || max_image_bytes < 1024 || max_jpeg_scans < 1 ||
      max_detections < 0 || max_map_points < 0 || max_features < 0 || max_class_name_bytes < 1) {
    return Invalid("limits: max_image_pixels >= 1, max_image_bytes >= 1024, max_jpeg_scans >= 1, "
                   "max_class_name_bytes >= 1 and the counts >= 0");
  }
  return absl::OkStatus();
}

absl::Status ValidatePrintable(const std::string& text, size_t max_bytes, const std::string& name) {
  if (text.empty() || text.size() > max_bytes) {
    return Invalid(absl::StrFormat("%s must be 1..%d bytes (got %d)", name, max_bytes, text.size()));
  }
  for (size_t i = 0; i < text.size(); ++i) {
    const auto c = static_cast<unsigned char>(text[i]);
    if (c < 0x20 || c == 0x7F) {
      return Invalid(absl::StrFormat("%s has a control character (0x%02x) at byte %d", name, c, i));
    }
  }
  return absl::OkStatus();
}

absl::Status ValidateCamera(const v1::CameraIntrinsics& c, const InputLimits& limits) {
  if (c.width_px() == 0 || c.height_px() == 0 || c.width_px() > 16384 || c.height_px() > 16384) {
    return Invalid(absl::StrFormat("camera size %ux%u px outside (0, 16384]", c.width_px(),
                                   c.height_px()));
  }
  if (static_cast<int64_t>(c.width_px()) * c.height_px() > limits.max_image_pixels) {
    return Invalid(absl::StrFormat("camera size %ux%u px is over the server's limit of %d pixels "
                                   "(limits.max_image_pixels)",
                                   c.width_px(), c.height_px(), limits.max_image_pixels));
  }
  for (double f : {c.fx_px(), c.fy_px()}) {
    if (!Finite(f) || f <= 0 || f >= 1e5) {
      return Invalid(absl::StrFormat("camera focal length %g px outside (0, 100000)", f));
    }
  }
  if (!Finite(c.cx_px()) || !Finite(c.cy_px()) || c.cx_px() < 0 || c.cy_px() < 0 ||
      c.cx_px() > c.width_px() || c.cy_px() > c.height_px()) {
    return Invalid(absl::StrFormat("camera principal point (%g, %g) px outside the %ux%u image",
                                   c.cx_px(), c.cy_px(), c.width_px(), c.height_px()));
  }
  const int n = c.distortion_size();
  if (n != 0 && n != 4 && n != 5 && n != 8) {
    return Invalid(absl::StrFormat("camera has %d distortion coefficients; expected 0, 4, 5 or 8", n));
  }
  for (double d : c.distortion()) {
    if (!Finite(d) || std::abs(d) > 100) {
      return Invalid(absl::StrFormat("camera distortion coefficient %g is not finite or absurd", d));
    }
  }
  return absl::OkStatus();
}

absl::Status ValidateSessionStart(const v1::SessionStart& s, const InputLimits& limits) {
  GEOLOC_RETURN_IF_ERROR(ValidatePrintable(s.drone_id(), 128, "SessionStart.drone_id"));
  if (!s.has_camera()) return Invalid("SessionStart.camera is required");
  if (absl::Status st = ValidateCamera(s.camera(), limits); !st.ok()) {
    return Invalid(absl::StrCat("SessionStart: ", st.message()));
  }
  if (s.resume_token().size() > 256) return Invalid("SessionStart.resume_token is too long");
  if (s.has_body_from_cam()) {
    GEOLOC_RETURN_IF_ERROR(ValidateRotation(s.body_from_cam(), "SessionStart.body_from_cam"));
  }
  return absl::OkStatus();
}

absl::Status ValidateGnssPrior(const v1::GnssPrior& g) {
  GEOLOC_RETURN_IF_ERROR(ValidateGeodetic(
      {g.position().latitude_deg(), g.position().longitude_deg(), g.position().height_m()}));
  if (!Finite(g.horizontal_sigma_m()) || g.horizontal_sigma_m() <= 0 ||
      !Finite(g.vertical_sigma_m()) || g.vertical_sigma_m() <= 0) {
    return Invalid("GNSS prior sigmas must be finite and > 0");
  }
  return absl::OkStatus();
}

absl::Status ValidateAttitude(const v1::AttitudePrior& a) {
  if (!Finite(a.roll_deg()) || !Finite(a.pitch_deg()) || !Finite(a.yaw_deg()) ||
      std::abs(a.roll_deg()) > 180 || std::abs(a.pitch_deg()) > 90 || std::abs(a.yaw_deg()) > 360) {
    return Invalid("attitude angles must be finite with |roll| <= 180, |pitch| <= 90, |yaw| <= 360");
  }
  if (!Finite(a.sigma_deg()) || a.sigma_deg() <= 0) return Invalid("attitude sigma must be > 0");
  return absl::OkStatus();
}

absl::Status ValidateCameraAttitude(const v1::CameraAttitude& a) {
  if (!Finite(a.roll_deg()) || !Finite(a.pitch_deg()) || !Finite(a.yaw_deg()) ||
      std::abs(a.roll_deg()) > 180 || std::abs(a.pitch_deg()) > 90 || std::abs(a.yaw_deg()) > 360) {
    return Invalid(absl::StrFormat(
        "camera_attitude (roll %g, pitch %g, yaw %g deg) must be finite with |roll| <= 180, "
        "pitch in [-90, 90], |yaw| <= 360",
        a.roll_deg(), a.pitch_deg(), a.yaw_deg()));
  }
  if (!Finite(a.tilt_sigma_deg()) || a.tilt_sigma_deg() <= 0 || a.tilt_sigma_deg() > 180) {
    return Invalid(absl::StrFormat("camera_attitude.tilt_sigma_deg %g must be in (0, 180]",
                                   a.tilt_sigma_deg()));
  }
  if (!Finite(a.yaw_sigma_deg()) || a.yaw_sigma_deg() <= 0) {
    return Invalid(absl::StrFormat(
        "camera_attitude.yaw_sigma_deg %g must be finite and > 0 (>= 180: heading unknown)",
        a.yaw_sigma_deg()));
  }
  return absl::OkStatus();
}

absl::Status ValidateRotation(const v1::Quaternion& q, const std::string& name) {
  for (double v : {q.w(), q.x(), q.y(), q.z()}) {
    if (!Finite(v)) return Invalid(absl::StrCat(name, " has a NaN or infinite value"));
  }
  const double norm = std::sqrt(q.w() * q.w() + q.x() * q.x() + q.y() * q.y() + q.z() * q.z());
  if (std::abs(norm - 1.0) > 1e-3) {
    return Invalid(absl::StrFormat("%s is not a unit quaternion (norm %.6f)", name, norm));
  }
  return absl::OkStatus();
}

absl::Status ValidateJpeg(const std::string& jpeg, const v1::CameraIntrinsics& camera,
                          const InputLimits& limits) {
  if (static_cast<int64_t>(jpeg.size()) > limits.max_image_bytes) {
    return Invalid(absl::StrFormat("JPEG is %d bytes, over the server's limit of %d "
                                   "(limits.max_image_bytes)",
                                   jpeg.size(), limits.max_image_bytes));
  }
  auto header = ReadJpegHeader(jpeg);
  if (!header.ok()) return header.status();
  if (header->width_px != static_cast<int>(camera.width_px()) ||
      header->height_px != static_cast<int>(camera.height_px())) {
    return Invalid(absl::StrFormat("JPEG is %dx%d px but the session camera is %ux%u px",
                                   header->width_px, header->height_px, camera.width_px(),
                                   camera.height_px()));
  }
  if (header->progressive) {
    // Only progressive streams can have many scans; the walk is one pass over the bytes.
    auto scans = CountJpegScans(jpeg);
    if (!scans.ok()) return scans.status();
    if (*scans > limits.max_jpeg_scans) {
      return Invalid(absl::StrFormat("progressive JPEG has %d scans, over the server's limit of "
                                     "%d (limits.max_jpeg_scans); send baseline JPEG",
                                     *scans, limits.max_jpeg_scans));
    }
  }
  return absl::OkStatus();
}

absl::Status ValidateKeyframe(const v1::Keyframe& k, const v1::CameraIntrinsics& camera,
                              uint64_t last_seq, const InputLimits& limits) {
  const std::string where = absl::StrCat("keyframe seq ", k.seq(), ": ");
  if (k.seq() == 0) return Invalid("keyframe seq must be >= 1");
  if (k.seq() <= last_seq) {
    return Invalid(absl::StrCat(where, "seq must increase (last accepted seq is ", last_seq, ")"));
  }
  if (!Finite(k.timestamp_s())) return Invalid(absl::StrCat(where, "timestamp is not finite"));
  if (!k.has_vo_from_cam()) return Invalid(absl::StrCat(where, "vo_from_cam is required"));
  const auto& q = k.vo_from_cam().rotation();
  const auto& t = k.vo_from_cam().translation();
  for (double v : {q.w(), q.x(), q.y(), q.z(), t.x(), t.y(), t.z()}) {
    if (!Finite(v)) return Invalid(absl::StrCat(where, "vo_from_cam has a NaN or infinite value"));
  }
  const double norm = std::sqrt(q.w() * q.w() + q.x() * q.x() + q.y() * q.y() + q.z() * q.z());
  if (std::abs(norm - 1.0) > 1e-3) {
    return Invalid(absl::StrFormat("%svo_from_cam rotation is not a unit quaternion (norm %.6f)",
                                   where, norm));
  }
  switch (k.content_case()) {
    case v1::Keyframe::kJpeg:
      if (absl::Status s = ValidateJpeg(k.jpeg(), camera, limits); !s.ok()) {
        return Invalid(absl::StrCat(where, s.message()));
      }
      break;
    case v1::Keyframe::kFeatures: {
      const auto& f = k.features();
      const size_t n = f.xy_px_size() / 2;
      if (n > static_cast<size_t>(limits.max_features)) {
        return Invalid(absl::StrFormat("%sfeatures: %d keypoints, over the server's limit of %d",
                                       where, n, limits.max_features));
      }
      if (f.xy_px_size() % 2 != 0 || f.descriptor_size() == 0 ||
          f.descriptors().size() != n * f.descriptor_size()) {
        return Invalid(absl::StrCat(where, "features: xy_px must hold 2N values and descriptors N * "
                                           "descriptor_size bytes"));
      }
      for (float v : f.xy_px()) {
        if (!std::isfinite(v)) return Invalid(absl::StrCat(where, "features: non-finite keypoint"));
      }
      break;
    }
    case v1::Keyframe::CONTENT_NOT_SET:
      return Invalid(absl::StrCat(where, "needs jpeg bytes or precomputed features"));
  }
  if (k.has_gnss()) {
    if (absl::Status s = ValidateGnssPrior(k.gnss()); !s.ok()) {
      return Invalid(absl::StrCat(where, s.message()));
    }
  }
  if (k.has_attitude()) {
    if (absl::Status s = ValidateAttitude(k.attitude()); !s.ok()) {
      return Invalid(absl::StrCat(where, s.message()));
    }
  }
  if (k.has_camera_attitude()) {
    if (absl::Status s = ValidateCameraAttitude(k.camera_attitude()); !s.ok()) {
      return Invalid(absl::StrCat(where, s.message()));
    }
  }
  if (k.has_altitude() && !FiniteAltitude(k.altitude())) {
    return Invalid(absl::StrCat(where, "altitude has a NaN or infinite value"));
  }
  if (k.map_points_size() > limits.max_map_points) {
    return Invalid(absl::StrFormat("%s%d map points, over the server's limit of %d", where,
                                   k.map_points_size(), limits.max_map_points));
  }
  if (k.detections_size() > limits.max_detections) {
    return Invalid(absl::StrFormat("%s%d detections, over the server's limit of %d", where,
                                   k.detections_size(), limits.max_detections));
  }
  for (const auto& p : k.map_points()) {
    if (!Finite(p.point_in_vo().x()) || !Finite(p.point_in_vo().y()) ||
        !Finite(p.point_in_vo().z()) || !std::isfinite(p.u_px()) || !std::isfinite(p.v_px())) {
      return Invalid(absl::StrCat(where, "map point ", p.point_id(), " has a non-finite value"));
    }
  }
  for (const auto& d : k.detections()) {
    if (!std::isfinite(d.x_min_px()) || !std::isfinite(d.x_max_px()) ||
        !std::isfinite(d.y_min_px()) || !std::isfinite(d.y_max_px()) ||
        !(d.x_min_px() <= d.x_max_px()) || !(d.y_min_px() <= d.y_max_px()) ||
        !(d.score() >= 0) || !(d.score() <= 1)) {
      return Invalid(absl::StrCat(where, "detection of track ", d.track_id(),
                                  " has a non-finite or inverted box or a score outside [0, 1]"));
    }
    if (absl::Status s = ValidatePrintable(d.class_name(), limits.max_class_name_bytes,
                                           "detection class_name");
        !s.ok() && !d.class_name().empty()) {
      return Invalid(absl::StrCat(where, "track ", d.track_id(), ": ", s.message()));
    }
  }
  return absl::OkStatus();
}

absl::Status ValidateLocalizeFrameRequest(const v1::LocalizeFrameRequest& r,
                                          const InputLimits& limits) {
  if (!r.has_camera()) return Invalid("LocalizeFrameRequest.camera is required");
  GEOLOC_RETURN_IF_ERROR(ValidateCamera(r.camera(), limits));
  GEOLOC_RETURN_IF_ERROR(ValidateJpeg(r.jpeg(), r.camera(), limits));
  if (r.has_altitude() && !FiniteAltitude(r.altitude())) {
    return Invalid("LocalizeFrameRequest.altitude has a NaN or infinite value");
  }
  if (r.has_prior()) GEOLOC_RETURN_IF_ERROR(ValidateGnssPrior(r.prior()));
  if (r.has_attitude()) GEOLOC_RETURN_IF_ERROR(ValidateAttitude(r.attitude()));
  if (r.has_camera_attitude()) GEOLOC_RETURN_IF_ERROR(ValidateCameraAttitude(r.camera_attitude()));
  return absl::OkStatus();
}

}  // namespace geoloc
