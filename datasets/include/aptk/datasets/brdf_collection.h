// A collection of measured BRDFs as one matrix: each material a row, the way the
// per-texel algorithms (material clustering, factorizations, fits) take an SVBRDF.
//
// The samples are the centres of a half/difference grid (theta_h sqrt-spaced, as
// MERL's tables, so the highlight is sampled densely), kept where both directions
// lie within max_theta of the normal: grazing measurements are the least reliable
// and fits of them the least trustworthy (Ngan et al. 2005 cut at 80 degrees too).
#pragma once

#include <string>
#include <vector>

#include "aptk/core/brdf.h"
#include "aptk/datasets/svbrdf.h"

namespace aptk::datasets {

struct BrdfCollection {
  std::vector<std::string> names;  ///< One per BRDF: SET/MATERIAL for neural BRDFs, the file stem for tables.
  std::vector<BrdfPtr> brdfs;
};

/// FILE.json: every neural BRDF in it (neural_brdf.h); a folder: its MERL .binary files in name
/// order; any other file: one BRDF spec per line (load_brdf; '#' starts a comment).
/// Throws InputError naming the path and what it expected.
BrdfCollection read_brdf_collection(const std::string& path);

struct BrdfSamplingOptions {
  int theta_h = 16;         ///< Cells along theta_h in [0, 90) degrees, sqrt-spaced.
  int theta_d = 8;          ///< Cells along theta_d in [0, 90) degrees.
  int phi_d = 4;            ///< Cells along phi_d in [0, 180) degrees (isotropy and reciprocity cover the rest).
  double max_theta = 80;    ///< Degrees: pairs with either direction further from the normal are dropped.

  void validate() const;
};

/// values: materials x 3S (RGB fastest), height 1, width = materials; wi, wo: 3 x S.
/// Throws InputError when a BRDF returns a non-finite value, naming it and the directions.
SvbrdfMatrix sample_brdf_collection(const BrdfCollection& collection, const BrdfSamplingOptions& options);

}  // namespace aptk::datasets
