// A simulated rig that fails (as a crash or a kill would) after a budget of frames:
// what the resume tests interrupt.
#pragma once

#include "aptk/acquisition/simulated_rig.h"
#include "aptk/core/error.h"

namespace aptk::test {

using acquisition::Device;
using acquisition::Frame;
using acquisition::Pattern;
using acquisition::SimulatedRig;
using acquisition::ProjectorDescription;
using acquisition::CameraDescription;

class FailingDevice final : public Device {
 public:
  FailingDevice(SimulatedRig& rig, std::uint64_t budget) : rig_(rig), budget_(budget) {}
  const ProjectorDescription& projector() const override { return rig_.projector(); }
  const CameraDescription& camera() const override { return rig_.camera(); }
  std::uint64_t frames_captured() const override { return rig_.frames_captured(); }
  bool coaxial() const override { return rig_.coaxial(); }
  bool set_exposure(double seconds) override { return rig_.set_exposure(seconds); }
  std::vector<Frame> capture(const std::vector<Pattern>& patterns) override {
    if (rig_.frames_captured() + patterns.size() > budget_) throw DeviceError("simulated crash");
    return rig_.capture(patterns);
  }

 private:
  SimulatedRig& rig_;
  std::uint64_t budget_;
};

}  // namespace aptk::test
