// CrsTransform over PROJ 9 (proj.h) and UTM over GeographicLib::UTMUPS.
#include "common/geo/crs_transform.h"

#include <proj.h>

#include <cmath>

#include "GeographicLib/UTMUPS.hpp"
#include "absl/strings/str_format.h"

namespace geoloc {

struct CrsTransform::Impl {
  PJ_CONTEXT* context = nullptr;
  PJ* transform = nullptr;
  ~Impl() {
    if (transform) proj_destroy(transform);
    if (context) proj_context_destroy(context);
  }
};

CrsTransform::CrsTransform(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
CrsTransform::CrsTransform(CrsTransform&&) noexcept = default;
CrsTransform& CrsTransform::operator=(CrsTransform&&) noexcept = default;
CrsTransform::~CrsTransform() = default;

absl::StatusOr<CrsTransform> CrsTransform::Create(const std::string& source_crs,
                                                  const std::string& target_crs) {
  auto impl = std::make_unique<Impl>();
  impl->context = proj_context_create();
  if (impl->context == nullptr) return absl::InternalError("proj_context_create failed");
  proj_log_level(impl->context, PJ_LOG_NONE);
  PJ* raw = proj_create_crs_to_crs(impl->context, source_crs.c_str(), target_crs.c_str(), nullptr);
  if (raw == nullptr) {
    const int err = proj_context_errno(impl->context);
    return absl::InvalidArgumentError(absl::StrFormat(
        "PROJ cannot transform '%s' -> '%s': %s", source_crs, target_crs,
        proj_context_errno_string(impl->context, err)));
  }
  impl->transform = proj_normalize_for_visualization(impl->context, raw);
  proj_destroy(raw);
  if (impl->transform == nullptr) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "PROJ cannot normalise axis order for '%s' -> '%s'", source_crs, target_crs));
  }
  return CrsTransform(std::move(impl));
}

namespace {
absl::StatusOr<Eigen::Vector3d> Apply(PJ_CONTEXT* ctx, PJ* pj, PJ_DIRECTION dir,
                                      const Eigen::Vector3d& in) {
  if (!in.allFinite()) return absl::InvalidArgumentError("coordinate has a non-finite value");
  proj_errno_reset(pj);
  PJ_COORD c = proj_coord(in.x(), in.y(), in.z(), 0);
  PJ_COORD out = proj_trans(pj, dir, c);
  if (proj_errno(pj) != 0 || !std::isfinite(out.xyz.x) || !std::isfinite(out.xyz.y)) {
    const int err = proj_errno(pj);
    return absl::InvalidArgumentError(absl::StrFormat(
        "PROJ could not transform (%.6f, %.6f, %.3f): %s", in.x(), in.y(), in.z(),
        err ? proj_context_errno_string(ctx, err) : "non-finite result"));
  }
  return Eigen::Vector3d(out.xyz.x, out.xyz.y, out.xyz.z);
}
}  // namespace

absl::StatusOr<Eigen::Vector3d> CrsTransform::Forward(const Eigen::Vector3d& source) const {
  return Apply(impl_->context, impl_->transform, PJ_FWD, source);
}

absl::StatusOr<Eigen::Vector3d> CrsTransform::Inverse(const Eigen::Vector3d& target) const {
  return Apply(impl_->context, impl_->transform, PJ_INV, target);
}

absl::StatusOr<UtmPoint> ToUtm(const GeodeticPoint& point) {
  if (absl::Status s = ValidateGeodetic(point); !s.ok()) return s;
  UtmPoint out;
  try {
    GeographicLib::UTMUPS::Forward(point.latitude_deg, point.longitude_deg, out.zone,
                                   out.northern, out.easting_m, out.northing_m);
  } catch (const GeographicLib::GeographicErr& e) {
    return absl::InvalidArgumentError(absl::StrFormat("UTM conversion failed: %s", e.what()));
  }
  out.height_m = point.height_m;
  return out;
}

absl::StatusOr<GeodeticPoint> FromUtm(const UtmPoint& point) {
  GeodeticPoint out;
  try {
    GeographicLib::UTMUPS::Reverse(point.zone, point.northern, point.easting_m, point.northing_m,
                                   out.latitude_deg, out.longitude_deg);
  } catch (const GeographicLib::GeographicErr& e) {
    return absl::InvalidArgumentError(absl::StrFormat("UTM conversion failed: %s", e.what()));
  }
  out.height_m = point.height_m;
  return out;
}

int UtmEpsg(int zone, bool northern) { return (northern ? 32600 : 32700) + zone; }

}  // namespace geoloc
