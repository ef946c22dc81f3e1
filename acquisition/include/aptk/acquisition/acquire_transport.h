// Measuring a transport end to end, as `aptk acquire dual|symmetric` does: a device
// from its spec, a planner by name, the journal, the capture loop, the transport
// with its statistics, and (for the simulated rig) its errors against the truth.
//
//   aptk::acquisition::AcquisitionOptions o;
//   o.device = "sim:scene.h5";                       // or dir:FOLDER, cmd:PROGRAM
//   o.planner = aptk::acquisition::PlannerKind::Adaptive;
//   const auto r = aptk::acquisition::acquire_transport(o);
//   aptk::acquisition::save_acquisition("T.h5", r, aptk::make_provenance("my tool", r.inputs));
//
// Devices (docs/devices.md):
//   sim:FILE     the simulated rig over the transport of FILE: a stored transport (CSR, dense
//                or H-matrix; coaxial when its /transport attribute coaxial = 1) or a procedural
//                scene of `aptk dataset symmetric` (coaxial); sizes and views come from the file.
//   dir:FOLDER   a rig's capture software exchanging pattern and frame files in FOLDER.
//   cmd:PROGRAM  PROGRAM run once per batch on the exchange folder.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "aptk/acquisition/auto_exposure.h"
#include "aptk/acquisition/device.h"
#include "aptk/acquisition/dual_photography.h"
#include "aptk/acquisition/journal.h"
#include "aptk/acquisition/planner.h"
#include "aptk/acquisition/simulated_rig.h"
#include "aptk/acquisition/symmetric_photography.h"
#include "aptk/acquisition/transport.h"
#include "aptk/acquisition/transport_io.h"
#include "aptk/acquisition/translucency_scan.h"
#include "aptk/core/provenance.h"
#include "aptk/core/summary.h"

namespace aptk::acquisition {

enum class DeviceKind { Simulated, Folder, Command };
/// `sim:FILE`, `dir:FOLDER` or `cmd:PROGRAM`.
struct DeviceSpec {
  DeviceKind kind = DeviceKind::Simulated;
  std::string where;
  std::string text() const;
};
/// Throws InputError "device 'x': expected sim:FILE.h5, dir:FOLDER or cmd:PROGRAM".
DeviceSpec parse_device_spec(std::string_view text);

/// adaptive (dual photography), brute (one pixel per pattern), fixed (blocks), symmetric.
enum class PlannerKind { Adaptive, BruteForce, FixedBlocks, Symmetric };
std::string_view to_string(PlannerKind k) noexcept;
/// The names to_string gives ("adaptive", "brute", "fixed", "symmetric"); InputError otherwise.
PlannerKind parse_planner_kind(std::string_view s);
/// Every name, for help texts and checks.
const std::vector<std::string>& planner_kind_names();

/// The exposure at which the brightest pixel of the floodlit scene T 1 fills `fill` of the
/// camera's range above its black level: the given exposure when it already does not
/// saturate, a shorter one otherwise (real rigs differ in brightness by orders of magnitude).
double exposure_below_saturation(const LinearOperator& T, const CameraDescription& camera, double fill = 0.8);

struct AcquisitionOptions {
  std::string device;                        ///< sim:FILE, dir:FOLDER or cmd:PROGRAM (required).
  PlannerKind planner = PlannerKind::Adaptive;
  /// The camera's radiometry: 16 bits and 20000 photo-electrons per unit of light by default
  /// (an HDR-like sensor); the size and views of dir: and cmd: rigs (sim: takes the file's).
  CameraDescription camera;
  /// The projector: its size and views for dir: and cmd: rigs, its response everywhere.
  ProjectorDescription projector;
  SensorModel sensor;                        ///< sim: the noise of the simulated rig.
  double timeout_seconds = 60;               ///< dir: seconds to wait for each frame.
  std::string exchange;                      ///< cmd: folder of the pattern and frame files (required for cmd:).
  DualPhotographyOptions dual;               ///< planner = adaptive.
  int block = 4;                             ///< planner = fixed: block size in projector pixels.
  int batch = 64;                            ///< planner = brute or fixed: patterns per batch.
  SymmetricPhotographyOptions symmetric;     ///< planner = symmetric.
  /// Meter the exposure through the device before planning (meter_exposure, starting from
  /// camera.exposure), so that the floodlit scene uses the sensor's range; a resumed run takes
  /// the exposure its journal metered. Off: camera.exposure as given.
  bool auto_exposure = true;
  AutoExposureOptions metering;
  /// Without auto_exposure, planner = symmetric with sim:: shorten the exposure so that the
  /// floodlit scene stays below saturation (exposure_below_saturation, from the scene itself).
  bool limit_exposure = true;
  /// Per-level HDR (planner = symmetric or adaptive; brute and fixed predict no frame): frames the
  /// planner predicts dim are exposed longer, up to per_level_exposure.max_scale times the base
  /// exposure. Off by default: on a coaxial rig a lit pixel's own direct light is nearly as bright
  /// as the flood's peak, so frames gain at most 8x on nine views (none on one), and
  /// docs/performance.md measures no gain in error at the default eps; dual photography gains a
  /// little error for more patterns (docs/performance.md).
  bool hdr = false;
  PerLevelExposure per_level_exposure;
  std::string journal;                       ///< Folder journaling every batch (empty: none).
  bool resume = false;                       ///< Continue the run journaled in `journal`.
  int threads = 0;
  ProgressCallback progress;                 ///< Returns false to cancel (the journal keeps what was captured).

  AcquisitionOptions();
  /// Throws InputError "AcquisitionOptions::field = value: rule".
  void validate() const;
  OptionValues describe() const;
};

/// Below this signal_fill a run is reported as dim (in AcquisitionResult::warnings).
inline constexpr double kLowSignalFill = 0.1;

struct AcquisitionResult {
  TransportFile transport;           ///< CSR (dual photography and baselines) or H-matrix (symmetric).
  std::string planner;               ///< The planner's own name ("dual-photography", ...).
  PlannerStats stats;
  SymmetricPhotographyStats symmetric;  ///< planner = symmetric.
  AcquireReport report;              ///< Batches and frames, captured and replayed from the journal.
  std::uint64_t frames_captured_by_device = 0;
  double exposure = 0;               ///< The camera exposure used (s).
  /// The metering (AcquisitionOptions::auto_exposure), when it ran or was taken from the journal.
  std::optional<AutoExposure> auto_exposure;
  /// The floodlit scene's brightest camera pixel as a fraction of the camera's range above its
  /// black level, predicted from the measured transport (T 1) at `exposure`: how much of the
  /// sensor the run used. Below kLowSignalFill the transport is noise-bound, and a warning says so.
  double signal_fill = 0;
  /// One line each: a dim run (with the exposure that would fill 80%), a symmetry check that
  /// could not be made (no block far enough above the noise).
  std::vector<std::string> warnings;
  std::optional<TransportErrors> truth;  ///< sim:: against the transport the frames were rendered from.
  std::vector<std::string> inputs;   ///< Files the result depends on (sim:'s), for provenance.
  Summary summary;
};

/// Throws InputError for bad options or device specs, DeviceError for a failing rig,
/// Cancelled when the progress callback asks to stop.
AcquisitionResult acquire_transport(const AcquisitionOptions& options);
/// The same run through a device of the caller's (a rig its own program drives, the Python
/// module's devices): options.device is not used; the projector and camera are the device's;
/// `run_id` names the rig in the journal's key, so a resumed journal must come from it.
AcquisitionResult acquire_transport(const AcquisitionOptions& options, Device& device, const std::string& run_id);

/// A device opened from options.device (sim:, dir:, cmd:, with the options' camera, projector,
/// sensor, timeout and exchange folder) for a procedure of the caller's own, such as a
/// translucency scan: the device, the name of the rig, and the files sim: reads.
struct OpenedDevice {
  std::unique_ptr<Device> device;
  std::string run_id;
  std::vector<std::string> inputs;
};
OpenedDevice open_device(const AcquisitionOptions& options);

/// Writes `t` through a temporary renamed into place, `more` adding attributes or datasets
/// before the rename.
void save_transport(const std::string& path, const TransportFile& t, const Provenance& provenance,
                    const std::function<void(h5::File&)>& more = {});
/// The transport with the run's root attributes (planner, patterns, levels, per-level
/// statistics, exposure, the summary, errors against the truth), written once and atomically.
void save_acquisition(const std::string& path, const AcquisitionResult& r, const Provenance& provenance);

}  // namespace aptk::acquisition
