// The orthophoto registrar (OrthoRegistrar) as an engine::Engine: maps the shared KeyframeInput
// to an OrthoPrior, registers the decoded grey image, and returns the registration as a fix
// candidate (FixCandidate::detail holds the full OrthoRegistration for object geolocation).
#pragma once

#include "engine/core/engine.h"
#include "engine/localization/ortho_registrar.h"

namespace geoloc {

// The registrar's prior for an engine input: position, sigma, AGL; the camera attitude prior as
// enu_from_cam with attitude_sigma_deg = tilt sigma and yaw_sigma_deg = heading sigma (>= 180:
// heading unknown). Without an attitude prior the registrar's defaults stay. Requires
// input.position.
OrthoPrior ToOrthoPrior(const engine::KeyframeInput& input);

class OrthoEngine final : public engine::Engine {
 public:
  // `registrar` and `store` (the registrar's) must outlive the engine.
  OrthoEngine(const OrthoRegistrar* registrar, ReferenceStore* store)
      : registrar_(registrar), store_(store) {}

  const char* name() const override { return "ortho"; }
  ReferenceKind kind() const override { return ReferenceKind::kOrthoTile; }
  // One R*Tree query over the widest box the registrar could search (search radius + the
  // largest footprint); false without a position prior (no global ortho search).
  absl::StatusOr<bool> HasDataNear(const engine::KeyframeInput& input) const override;
  absl::StatusOr<engine::EngineResult> Localize(const engine::KeyframeInput& input) const override;

 private:
  const OrthoRegistrar* registrar_;
  ReferenceStore* store_;
};

}  // namespace geoloc
