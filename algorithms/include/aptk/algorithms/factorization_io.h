// Factorizations on disk (docs/file-format.md, "Factorization results"):
//   <group>/W (m x k), <group>/H (k x n), <group>/history (iterations x 4:
//   iteration, objective, relative_error, seconds), and when present
//   singular_values, explained_variance_ratio, mean, labels; attributes method,
//   status, message, iterations, seconds and option.<name> for every option.
#pragma once

#include <string_view>

#include "aptk/algorithms/factorization.h"
#include "aptk/core/data_matrix.h"
#include "aptk/core/h5file.h"
#include "aptk/core/provenance.h"

namespace aptk {

/// An iteration history as a dataset (iterations x 4: iteration, objective, relative_error,
/// seconds), for every iterative result (factorizations, Tucker).
void write_history(h5::File& file, const std::string& dataset, const std::vector<IterationRecord>& history);
/// The history at `dataset`; empty when it is absent or not 4 columns wide, InputError when an
/// iteration number is not a count.
std::vector<IterationRecord> read_history(const h5::File& file, const std::string& dataset);

void write_factorization(h5::File& file, std::string_view group, const Factorization& f);
Factorization read_factorization(const h5::File& file, std::string_view group);

/// The result file of a factorization of `source`'s matrix, written once and atomically (a
/// temporary renamed into place): the layout above at the root, the source's attributes
/// (DataSource::write_attributes), `relative_error` and provenance. Collective: distributed,
/// f.W and f.labels hold this process's rows (source.rows): W's rows are written by their
/// processes (parallel HDF5) or handed to rank 0, the labels gathered to rank 0.
void save_factorization(const std::string& path, const Factorization& f, const DataSource& source,
                                   double relative_error, const Provenance& provenance,
                                   const Communicator& comm = serial_communicator());

/// Convergence picture: relative error (log scale) against iteration.
void write_convergence_plot(const std::string& path, const std::vector<const Factorization*>& runs,
                            const std::vector<std::string>& labels);

}  // namespace aptk
