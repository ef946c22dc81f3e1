// Tabulated isotropic BRDFs on a half/difference grid, the MERL binary
// format, and resampling of any BRDF onto such a grid.
//
// A table holds RGB values at (theta_h, theta_d, phi_d) cells, phi_d in
// [0, pi) (reciprocity), with a per-cell confidence (0 = not measured). Cell
// indices follow the MERL convention (Matusik et al. 2003):
//   i_h = floor(sqrt(theta_h / (pi/2)) * n_h)       (Sqrt mapping; Linear: theta_h / (pi/2) * n_h)
//   i_d = floor(theta_d / (pi/2) * n_d)
//   i_p = floor(phi_d / pi * n_p)
// clamped into range; evaluation returns the value of the cell a direction
// pair falls into (nearest cell, as MERL's reference code). Values are
// row-major [channel][i_h][i_d][i_p].
//
// MERL binary files: three int32 dimensions (90, 90, 180), then 3 x 90 x 90 x 180
// float64 values (red, green, blue blocks), scaled on read by 1/1500, 1.15/1500
// and 1.66/1500; negative values mark unmeasured cells.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "aptk/core/brdf.h"
#include "aptk/core/half_difference.h"
#include "aptk/core/provenance.h"

namespace aptk {

enum class ThetaHMapping { Sqrt, Linear };

struct HalfDiffGrid {
  int theta_h = 90;
  int theta_d = 90;
  int phi_d = 180;
  ThetaHMapping mapping = ThetaHMapping::Sqrt;
  std::size_t cells() const { return std::size_t(theta_h) * theta_d * phi_d; }
  std::size_t index(int ih, int id, int ip) const { return (std::size_t(ih) * theta_d + id) * phi_d + ip; }
  /// Cell of a (reduced) half/difference coordinate.
  std::array<int, 3> cell(const HalfDiff& hd) const;
  /// Angles at a cell's centre (theta_h, theta_d, phi_d).
  HalfDiff center(int ih, int id, int ip) const;
  void validate() const;
};

class BrdfTable final : public Brdf {
 public:
  BrdfTable() = default;
  explicit BrdfTable(HalfDiffGrid grid, std::string name = "table");

  std::string name() const override { return name_; }
  Eigen::Vector3d eval(const Eigen::Vector3d& wi, const Eigen::Vector3d& wo) const override;
  using Brdf::eval;
  /// Tables are built from reciprocal data by construction (phi_d mod pi).
  bool reciprocal() const override { return true; }

  const HalfDiffGrid& grid() const { return grid_; }
  /// channel 0..2, cell index from HalfDiffGrid::index.
  double& value(int channel, std::size_t cell) { return values_[std::size_t(channel) * grid_.cells() + cell]; }
  double value(int channel, std::size_t cell) const { return values_[std::size_t(channel) * grid_.cells() + cell]; }
  /// 0 = unmeasured; evaluation of an unmeasured cell gives 0.
  double& confidence(std::size_t cell) { return confidence_[cell]; }
  double confidence(std::size_t cell) const { return confidence_[cell]; }
  std::vector<double>& values() { return values_; }
  const std::vector<double>& values() const { return values_; }
  const std::vector<double>& confidences() const { return confidence_; }

 private:
  HalfDiffGrid grid_;
  std::string name_;
  std::vector<double> values_;      // 3 x cells
  std::vector<double> confidence_;  // cells
};

/// Reads a MERL .binary file; throws InputError naming the size or header that is wrong.
BrdfTable read_merl(const std::string& path);
/// Writes a 90 x 90 x 180 sqrt-mapped table as MERL .binary (atomically).
void write_merl(const BrdfTable& table, const std::string& path);
/// HDF5 layout: /brdf (3 x n_h x n_d x n_p, axes channel,theta_h,theta_d,phi_d), /confidence,
/// attributes mapping and name.
void write_brdf_table(const BrdfTable& table, const std::string& path, const Provenance* provenance = nullptr);
BrdfTable read_brdf_table(const std::string& path);

/// Samples any BRDF at every cell centre of `grid` (OpenMP over cells).
BrdfTable resample(const Brdf& brdf, const HalfDiffGrid& grid);

}  // namespace aptk
