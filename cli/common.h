// Helpers shared by the CLI verbs: loading data matrices from HDF5 with their
// image grid, pictures of factors, output naming and JSON summaries.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "aptk/core/communicator.h"
#include "aptk/core/image.h"
#include "aptk/core/tensor.h"

namespace aptk::cli {

/// A dataset unfolded into a matrix: rows are the leading `row_axes` axes.
struct DataMatrix {
  Eigen::MatrixXd X;
  std::string file;
  std::string dataset;
  Shape shape;
  std::vector<std::string> axes;
  std::size_t row_axes = 1;
  /// (height, width) when the rows index an image grid (leading axes y, x).
  std::optional<std::pair<int, int>> grid;
  /// Where X's rows lie among all rows (all of them unless the data are distributed).
  RowLayout rows;
  std::string spec() const { return file + ":" + dataset; }
};

/// The processes running this command: MPI_COMM_WORLD under mpirun in an MPI
/// build, one process otherwise (main sets it).
const Communicator& world();
void set_world(const Communicator& comm);
/// InputError unless the command runs on one process (verbs and methods that are not distributed).
void require_one_process(std::string_view what);

/// The dataset a file means when none is named: /svbrdf, /X, /A, /data, or its only dataset.
std::string default_dataset(const std::string& file);
/// Loads IN.h5[:/dataset]. row_axes = 0 picks 2 when the axes start with "y,x", else 1.
/// Checks for NaN/Inf and names the first bad entry by its multi-index.
DataMatrix load_data_matrix(const std::string& spec, std::size_t row_axes = 0);
/// Collective: this process's block of rows, read as a hyperslab of the dataset's
/// first axis (blocks of row_block() over it); an error on any process is the
/// same error on all.
DataMatrix load_data_matrix(const std::string& spec, std::size_t row_axes, const Communicator& comm);

/// FILE.h5:/dataset as a matrix; without a dataset in the spec, `default_dataset`
/// (an error naming `flag` when that is empty too).
Eigen::MatrixXd read_matrix_spec(const std::string& spec, const std::string& flag,
                                 const std::string& default_dataset = "");
/// Rows `rows` of such a matrix (a hyperslab read), checked to have `total` rows in all.
Eigen::MatrixXd read_matrix_rows_spec(const std::string& spec, const std::string& flag, const RowLayout& rows);

/// Collective: each process writes its rows `local` of `dataset` (created with
/// allocate_early, all rows) in the file rank 0 created at `path`: through MPI-IO
/// when HDF5 is the parallel build and every process sees the file, else by
/// gathering the rows to rank 0, which writes them.
void write_distributed_rows(const std::string& path, const std::string& dataset, const Eigen::MatrixXd& local,
                            const RowLayout& rows, const Communicator& comm);

/// "out/run.h5" + "weights.png" -> "out/run-weights.png".
std::string sibling_path(const std::string& output, const std::string& suffix);

/// One picture per column of W reshaped to the grid, captioned and tiled.
/// signed_maps: green/red for signed factors (PCA), else grayscale scaled to each map's max.
/// columns = 0: up to 4 per row. captions, when given, replace prefix + index.
Image weight_map_montage(const Eigen::MatrixXd& W, int height, int width, bool signed_maps,
                         const std::string& caption_prefix = "k=", int columns = 0,
                         const std::vector<std::string>& captions = {});
/// A rendered (linear radiance) picture: PNG sRGB-encoded, .pfm/.exr linear.
void write_picture(const std::string& path, const Image& img);

/// Labels as a colour map (viridis over the label range).
Image label_map(const std::vector<int>& labels, int clusters, int height, int width);

/// "x,y,z" (normalized) or "theta,phi" in degrees; throws InputError naming the flag.
Eigen::Vector3d parse_direction(const std::string& text, const std::string& flag);

/// Reads an SVBRDF file (/svbrdf with /lights and /views): the texel x (3 samples)
/// matrix, the shared sample directions, the grid, and ground-truth labels when present.
struct SvbrdfInput {
  Eigen::MatrixXd values;     // texels x 3S
  Eigen::Matrix3Xd wi, wo;    // 3 x S
  Eigen::Matrix3Xd lights, views;  // the grid behind the samples: S = lights x views
  Eigen::MatrixXd truth_weights;   // texels x materials, empty if absent
  int height = 0, width = 0;
  std::vector<int> truth_labels;  // argmax of /truth/weights, empty if absent
  int truth_materials = 0;
  std::vector<std::string> truth_names;
};
SvbrdfInput load_svbrdf_input(const std::string& file);

/// Prints a JSON document on stdout (for --json).
void print_json(const nlohmann::json& j);

/// Common flags.
struct CommonFlags {
  bool json = false;
  bool quiet = false;
  int threads = 0;
};
void add_common_flags(CLI::App* app, CommonFlags& flags, bool with_threads = true);

/// The command line as one string, for provenance.
std::string command_line();
void set_command_line(int argc, char** argv);

}  // namespace aptk::cli
