// Factorizations on disk (docs/file-format.md, "Factorization results"):
//   <group>/W (m x k), <group>/H (k x n), <group>/history (iterations x 4:
//   iteration, objective, relative_error, seconds), and when present
//   singular_values, explained_variance_ratio, mean, labels; attributes method,
//   status, message, iterations, seconds and option.<name> for every option.
#pragma once

#include <string_view>

#include "aptk/algorithms/factorization.h"
#include "aptk/core/h5file.h"

namespace aptk {

void write_factorization(h5::File& file, std::string_view group, const Factorization& f);
Factorization read_factorization(const h5::File& file, std::string_view group);

/// Convergence picture: relative error (log scale) against iteration.
void write_convergence_plot(const std::string& path, const std::vector<const Factorization*>& runs,
                            const std::vector<std::string>& labels);

}  // namespace aptk
