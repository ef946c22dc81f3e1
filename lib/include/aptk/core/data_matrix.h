// Data matrices from HDF5 datasets: the first step of every factorization.
//
// A dataset spec is FILE.h5:/group/data or FILE.h5:group/data (as h5py names
// datasets), or FILE.h5 alone for the file's default dataset (/svbrdf, /X, /A,
// /data, /T, or its only dataset). An N-D dataset is unfolded into a matrix whose
// rows are its leading `row_axes` axes and whose columns are the rest, row-major
// (numpy's reshape). Which axes form the rows comes from the dataset's `axes`
// attribute (y,x,...: the texels of an image grid, 2 leading axes; otherwise 1) or
// from DataMatrixOptions::row_axes; a dataset of three or more axes without either
// is refused with what to pass, never unfolded by a guess. The source (spec,
// shape, axes, row axes, grid) is recorded in every result (write_source).
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "aptk/core/eigen.h"

#include "aptk/core/communicator.h"
#include "aptk/core/h5file.h"
#include "aptk/core/tensor.h"

namespace aptk {

struct DataMatrixOptions {
  /// Leading axes that form the rows; 0: from the `axes` attribute (2 when they start
  /// "y,x" and there are more than two, else 1), required for a dataset of 3+ axes without one.
  std::size_t row_axes = 0;
};

/// Where a matrix came from and how it was unfolded.
struct DataSource {
  std::string file;
  std::string dataset;
  Shape shape;                      ///< The dataset's shape.
  std::vector<std::string> axes;    ///< Its axis names (empty when it has no `axes` attribute).
  std::size_t row_axes = 1;         ///< Leading axes that form the rows.
  /// (height, width) when the rows index an image grid (leading axes y, x).
  std::optional<std::pair<int, int>> grid;
  /// Where this process's rows lie among all rows (all of them unless the data are distributed).
  RowLayout rows;

  std::string spec() const { return file + ":" + dataset; }
  /// Root attributes of a result: input, input_shape, input_axes (when named), row_axes, grid.
  void write_attributes(h5::File& file, std::string_view object = "/") const;
  /// The same attributes back (file and dataset from `input`).
  static DataSource read_attributes(const h5::File& file, std::string_view object = "/");
};

/// A dataset unfolded into a matrix (this process's rows of it, when distributed).
struct DataMatrix : DataSource {
  Eigen::MatrixXd X;
};

/// The same at float32, for data stored as float32 (others are rounded to it): what the
/// algorithms that take a float operator (SVD, PCA, NMF) keep in memory.
struct DataMatrixF : DataSource {
  Eigen::MatrixXf X;
};

/// The dataset a file means when none is named: /svbrdf, /X, /A, /data, /T, or its only
/// dataset; InputError listing them when several remain.
std::string default_dataset(const h5::File& file);

/// Loads and unfolds a dataset spec; InputError naming the first non-finite entry by its
/// N-D index, a scalar or empty dataset, or axes that do not determine the rows.
DataMatrix load_data_matrix(const std::string& spec, const DataMatrixOptions& options = {});
/// Collective: this process's block of rows, read as a hyperslab of the dataset's first axis
/// (row_block() over it); an error on any process is the same error on all.
DataMatrix load_data_matrix(const std::string& spec, const DataMatrixOptions& options, const Communicator& comm);
/// load_data_matrix at float32 (one process).
DataMatrixF load_data_matrix_f(const std::string& spec, const DataMatrixOptions& options = {});
/// The element type a source's dataset is stored as: "float32", "float64", "uint8", ...
std::string stored_type(const DataSource& source);
/// The source a spec means, without reading its values (shape, axes and rows checked as above).
DataSource describe_dataset(const std::string& spec, const DataMatrixOptions& options = {});

/// FILE.h5:/dataset as a matrix (2-D, or 1-D as one column); without a dataset in the spec,
/// `fallback` (an InputError naming `what` when that is empty too).
Eigen::MatrixXd read_matrix_spec(const std::string& spec, std::string_view what, const std::string& fallback = "");
/// Rows `rows` of such a matrix (a hyperslab read), checked to have rows.total rows in all.
Eigen::MatrixXd read_matrix_rows_spec(const std::string& spec, std::string_view what, const RowLayout& rows);

/// Collective: each process writes its rows `local` of `dataset` (created with
/// allocate_early, all rows) in the file rank 0 created at `path`: through MPI-IO when
/// HDF5 is the parallel build and every process sees the file, else by gathering the rows
/// to rank 0, which writes them.
void write_distributed_rows(const std::string& path, const std::string& dataset, const Eigen::MatrixXd& local,
                            const RowLayout& rows, const Communicator& comm);

}  // namespace aptk
