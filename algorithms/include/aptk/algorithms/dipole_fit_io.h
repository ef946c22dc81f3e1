// Inputs and outputs of dipole fits: radial fall-off tables and the fit's HDF5 layout
// (docs/file-format.md).
#pragma once

#include <string>

#include "aptk/algorithms/dipole_fit.h"
#include "aptk/core/h5file.h"

namespace aptk {

/// A text table, one radius per line: "r v" or "r v_red v_green v_blue" (separated by spaces,
/// tabs or commas; '#' starts a comment; a first line that is not numbers is a header).
/// Optionally a last column "count" when the header names it. Throws InputError naming the
/// file and line.
RadialProfile read_radial_profile(const std::string& path);

/// GROUP/sigma_a, /sigma_s_prime, /scale, /sigma_tr, /mean_free_path, /reduced_albedo,
/// /total_reflectance, /rms_error: one value per fit (a channel, or a point of a scan); with
/// `columns` > 1, fits.size() / columns rows of `columns` fits each (a colour scan's points x
/// channels), as matrices.
void write_dipole_channels(h5::File& file, const std::string& group, const std::vector<DipoleChannelFit>& fits,
                           int columns = 1);

/// /dipole/sigma_a, /sigma_s_prime, /scale, /sigma_tr, /mean_free_path, /reduced_albedo,
/// /total_reflectance, /rms_error (one value per channel), /dipole/profile/{radius, values,
/// counts, fitted}; attributes eta and the summary.
void write_dipole_fit(h5::File& file, const DipoleFit& fit, const RadialProfile& profile);

}  // namespace aptk
