// FusionInputsRecord <-> its stored JSON form (db/fusion_inputs_codec.h).
#include "db/fusion_inputs_codec.h"

#include <cmath>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"
#include "db/record_checks.h"

namespace geoloc::internal {
namespace {

constexpr int kVersion = 1;

using Json = nlohmann::json;

Json Array(const double* values, int n) {
  Json out = Json::array();
  for (int i = 0; i < n; ++i) out.push_back(values[i]);
  return out;
}

absl::Status ReadArray(const Json& j, const char* key, double* values, int n) {
  if (!j.contains(key) || !j[key].is_array() || static_cast<int>(j[key].size()) != n) {
    return absl::DataLossError(absl::StrCat("stored fusion inputs: \"", key, "\" is not an array of ", n,
                                            " numbers"));
  }
  for (int i = 0; i < n; ++i) {
    if (!j[key][i].is_number()) {
      return absl::DataLossError(absl::StrCat("stored fusion inputs: \"", key, "\"[", i,
                                              "] is not a number"));
    }
    values[i] = j[key][i].get<double>();
  }
  return absl::OkStatus();
}

absl::Status ReadNumber(const Json& j, const char* key, double* value) {
  if (!j.contains(key) || !j[key].is_number()) {
    return absl::DataLossError(absl::StrCat("stored fusion inputs: \"", key, "\" is not a number"));
  }
  *value = j[key].get<double>();
  return absl::OkStatus();
}

}  // namespace

absl::Status CheckFusionInputs(const FusionInputsRecord& f) {
  if (f.seq == 0) return absl::InvalidArgumentError("fusion inputs seq must be >= 1");
  GEOLOC_RETURN_IF_ERROR(CheckFitsInt64(f.seq, "fusion inputs seq"));
  if (f.has_gnss) {
    GEOLOC_RETURN_IF_ERROR(CheckFinite(f.gnss_position_enu, 3, "fusion inputs gnss position"));
    const double sigmas[2] = {f.gnss_horizontal_sigma_m, f.gnss_vertical_sigma_m};
    GEOLOC_RETURN_IF_ERROR(CheckFinite(sigmas, 2, "fusion inputs gnss sigmas"));
  }
  if (f.has_attitude) {
    GEOLOC_RETURN_IF_ERROR(CheckFinite(f.attitude_enu_from_cam_q, 4, "fusion inputs attitude"));
    const double sigmas[2] = {f.attitude_tilt_sigma_rad, f.attitude_yaw_sigma_rad};
    GEOLOC_RETURN_IF_ERROR(CheckFinite(sigmas, 2, "fusion inputs attitude sigmas"));
  }
  if (f.has_height) {
    const double height[2] = {f.height_up_m, f.height_sigma_m};
    GEOLOC_RETURN_IF_ERROR(CheckFinite(height, 2, "fusion inputs height"));
  }
  for (const FusionFixRecord& fix : f.fixes) {
    GEOLOC_RETURN_IF_ERROR(CheckFinite(fix.position_enu, 3, "fusion inputs fix position"));
    GEOLOC_RETURN_IF_ERROR(CheckFinite(fix.covariance_enu, 9, "fusion inputs fix covariance"));
    GEOLOC_RETURN_IF_ERROR(CheckFinite(fix.enu_from_cam_q, 4, "fusion inputs fix rotation"));
    GEOLOC_RETURN_IF_ERROR(
        CheckFinite(&fix.rotation_sigma_rad, 1, "fusion inputs fix rotation sigma"));
  }
  if (f.has_answer_position) {
    GEOLOC_RETURN_IF_ERROR(CheckGeodetic(f.answer_latitude_deg, f.answer_longitude_deg,
                                         f.answer_height_m, "fusion inputs answer position"));
  }
  return absl::OkStatus();
}

std::string EncodeFusionInputs(const FusionInputsRecord& f) {
  Json j;
  j["v"] = kVersion;
  if (f.has_gnss) {
    j["gnss"] = {{"p", Array(f.gnss_position_enu, 3)},
                 {"h", f.gnss_horizontal_sigma_m},
                 {"v", f.gnss_vertical_sigma_m}};
  }
  if (f.has_attitude) {
    j["attitude"] = {{"q", Array(f.attitude_enu_from_cam_q, 4)},
                     {"tilt", f.attitude_tilt_sigma_rad},
                     {"yaw", f.attitude_yaw_sigma_rad}};
  }
  if (f.has_height) j["height"] = {{"up", f.height_up_m}, {"sigma", f.height_sigma_m}};
  Json fixes = Json::array();
  for (const FusionFixRecord& fix : f.fixes) {
    Json one = {{"source", fix.source},
                {"p", Array(fix.position_enu, 3)},
                {"cov", Array(fix.covariance_enu, 9)},
                {"rot_sigma", fix.rotation_sigma_rad}};
    if (fix.has_rotation) one["q"] = Array(fix.enu_from_cam_q, 4);
    fixes.push_back(std::move(one));
  }
  j["fixes"] = std::move(fixes);
  if (f.has_answer_position) {
    j["answer"] = {f.answer_latitude_deg, f.answer_longitude_deg, f.answer_height_m};
  }
  return j.dump();
}

absl::StatusOr<FusionInputsRecord> DecodeFusionInputs(const std::string& text, int64_t session_id,
                                                      uint64_t seq) {
  const Json j = Json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) {
    return absl::DataLossError(absl::StrCat("stored fusion inputs of session ", session_id,
                                            " seq ", seq, " are not a JSON object"));
  }
  if (!j.contains("v") || !j["v"].is_number_integer() || j["v"].get<int>() < 1 ||
      j["v"].get<int>() > kVersion) {
    return absl::DataLossError(absl::StrCat("stored fusion inputs of session ", session_id,
                                            " seq ", seq, " have no version this build reads (",
                                            kVersion, ")"));
  }
  FusionInputsRecord f;
  f.session_id = session_id;
  f.seq = seq;
  if (j.contains("gnss")) {
    const Json& g = j["gnss"];
    f.has_gnss = true;
    GEOLOC_RETURN_IF_ERROR(ReadArray(g, "p", f.gnss_position_enu, 3));
    GEOLOC_RETURN_IF_ERROR(ReadNumber(g, "h", &f.gnss_horizontal_sigma_m));
    GEOLOC_RETURN_IF_ERROR(ReadNumber(g, "v", &f.gnss_vertical_sigma_m));
  }
  if (j.contains("attitude")) {
    const Json& a = j["attitude"];
    f.has_attitude = true;
    GEOLOC_RETURN_IF_ERROR(ReadArray(a, "q", f.attitude_enu_from_cam_q, 4));
    GEOLOC_RETURN_IF_ERROR(ReadNumber(a, "tilt", &f.attitude_tilt_sigma_rad));
    GEOLOC_RETURN_IF_ERROR(ReadNumber(a, "yaw", &f.attitude_yaw_sigma_rad));
  }
  if (j.contains("height")) {
    f.has_height = true;
    GEOLOC_RETURN_IF_ERROR(ReadNumber(j["height"], "up", &f.height_up_m));
    GEOLOC_RETURN_IF_ERROR(ReadNumber(j["height"], "sigma", &f.height_sigma_m));
  }
  if (!j.contains("fixes") || !j["fixes"].is_array()) {
    return absl::DataLossError("stored fusion inputs: \"fixes\" is not an array");
  }
  for (const Json& one : j["fixes"]) {
    FusionFixRecord& fix = f.fixes.emplace_back();
    if (!one.contains("source") || !one["source"].is_number_integer()) {
      return absl::DataLossError("stored fusion inputs: a fix has no integer \"source\"");
    }
    fix.source = one["source"].get<int>();
    GEOLOC_RETURN_IF_ERROR(ReadArray(one, "p", fix.position_enu, 3));
    GEOLOC_RETURN_IF_ERROR(ReadArray(one, "cov", fix.covariance_enu, 9));
    GEOLOC_RETURN_IF_ERROR(ReadNumber(one, "rot_sigma", &fix.rotation_sigma_rad));
    if (one.contains("q")) {
      fix.has_rotation = true;
      GEOLOC_RETURN_IF_ERROR(ReadArray(one, "q", fix.enu_from_cam_q, 4));
    }
  }
  if (j.contains("answer")) {
    double answer[3];
    GEOLOC_RETURN_IF_ERROR(ReadArray(j, "answer", answer, 3));
    f.has_answer_position = true;
    f.answer_latitude_deg = answer[0];
    f.answer_longitude_deg = answer[1];
    f.answer_height_m = answer[2];
  }
  return f;
}

}  // namespace geoloc::internal
