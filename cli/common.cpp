#include "common.h"

#include <cmath>
#include <sstream>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "aptk/core/error.h"
#include "aptk/core/h5file.h"
#include "aptk/algorithms/brdf_fit.h"
#include "aptk/core/plot.h"
#include "aptk/datasets/svbrdf.h"

namespace aptk::cli {

using detail::concat;

namespace {
std::string g_command_line;
}

void set_command_line(int argc, char** argv) {
  g_command_line.clear();
  for (int i = 0; i < argc; ++i) {
    if (i) g_command_line += ' ';
    g_command_line += argv[i];
  }
}

std::string command_line() { return g_command_line; }

namespace {
const Communicator* g_world = nullptr;
}

const Communicator& world() { return g_world ? *g_world : serial_communicator(); }
void set_world(const Communicator& comm) { g_world = &comm; }

void require_one_process(std::string_view what) {
  if (world().size() > 1)
    throw InputError(concat(what, " runs on one process, not under mpirun with ", world().size(),
                            " processes (distributed: factor --method svd, pca, nmf, kmeans or acls; tensor --method sthosvd or hooi)"));
}

std::string default_dataset(const std::string& file) {
  const h5::File f = h5::File::open(file);
  for (const char* name : {"/svbrdf", "/X", "/A", "/data", "/T"})
    if (f.is_dataset(name)) return name;
  std::vector<std::string> datasets;
  for (const auto& o : f.list())
    if (!o.is_group) datasets.push_back(o.path);
  if (datasets.size() == 1) return datasets.front();
  if (datasets.empty()) throw InputError(concat("file '", file, "' holds no datasets"));
  std::string names;
  for (std::size_t i = 0; i < datasets.size() && i < 8; ++i) names += (i ? ", " : "") + datasets[i];
  throw InputError(concat("file '", file, "' holds several datasets (", names,
                          "); name one as FILE.h5:/dataset"));
}

DataMatrix load_data_matrix(const std::string& spec, std::size_t row_axes) {
  return load_data_matrix(spec, row_axes, serial_communicator());
}

DataMatrix load_data_matrix(const std::string& spec, std::size_t row_axes, const Communicator& comm) {
  DataMatrix d;
  collectively(comm, [&] {
    auto [file, dataset] = h5::parse_dataset_spec(spec);
    if (dataset.empty()) dataset = default_dataset(file);
    const h5::File f = h5::File::open(file);
    d.file = file;
    d.dataset = dataset;
    d.shape = f.shape(dataset);
    if (d.shape.empty()) throw InputError(concat(f.where(dataset), ": is a scalar, expected a matrix or tensor"));
    // Distributed, each process reads its block of the first axis.
    const RowBlock block = row_block(d.shape[0], comm.rank(), comm.size());
    Tensor<double> t = comm.size() == 1 ? f.read<double>(dataset) : f.read_slab<double>(dataset, 0, block.first, block.count);
    d.axes = t.axes();
    if (t.order() == 1) t = std::move(t).reshaped({t.size(), 1});
    const bool image_rows = t.axes().size() >= 2 && t.axes()[0] == "y" && t.axes()[1] == "x";
    if (row_axes == 0) row_axes = (image_rows && t.order() > 2) ? 2 : 1;
    if (row_axes >= t.order())
      throw InputError(concat(f.where(dataset), ": --row-axes ", row_axes, " leaves no column axes in shape ",
                              shape_to_string(d.shape)));
    d.row_axes = row_axes;
    if (image_rows && row_axes == 2) d.grid = std::make_pair(int(d.shape[0]), int(d.shape[1]));
    if (const std::ptrdiff_t bad = t.first_non_finite(); bad >= 0) {
      Shape idx = unravel_index(std::size_t(bad), t.shape());
      idx[0] += block.first;
      std::string where;
      for (std::size_t i = 0; i < idx.size(); ++i) where += (i ? ", " : "") + std::to_string(idx[i]);
      throw InputError(concat(f.where(dataset), ": entry (", where, ") is ", t[std::size_t(bad)],
                              ", expected finite values"));
    }
    d.X = t.matrix(row_axes);
    std::size_t inner = 1;  // matrix rows per index of the first axis
    for (std::size_t i = 1; i < row_axes; ++i) inner *= d.shape[i];
    d.rows = {block.first * inner, std::size_t(d.X.rows()), d.shape[0] * inner};
    if (shape_product(d.shape) == 0)
      throw InputError(concat(f.where(dataset), ": is empty (shape ", shape_to_string(d.shape), ")"));
  });
  return d;
}

namespace {
Tensor<double> row_major(const Eigen::MatrixXd& m) {
  Tensor<double> t({std::size_t(m.rows()), std::size_t(m.cols())});
  t.matrix(1) = m;
  return t;
}
}  // namespace

void write_distributed_rows(const std::string& path, const std::string& dataset, const Eigen::MatrixXd& local,
                            const RowLayout& rows, const Communicator& comm) {
  std::error_code ec;
  const bool visible = std::filesystem::exists(path, ec);  // node-local storage: only rank 0 sees it
  const bool parallel = h5::File::parallel_io_available() && comm.max(visible ? 0.0 : 1.0) == 0;
  if (parallel) {
    collectively(comm, [&] {
      h5::File f = h5::File::open_parallel(path, comm);
      f.write_rows(dataset, rows.first, row_major(local));
      f.close();
    });
    return;
  }
  const Eigen::MatrixXd all = gather_rows(comm, local);
  collectively(comm, [&] {
    if (comm.is_root()) h5::File::open(path, h5::File::Mode::ReadWrite).write_rows(dataset, 0, row_major(all));
  });
}

Eigen::MatrixXd read_matrix_rows_spec(const std::string& spec, const std::string& flag, const RowLayout& rows) {
  auto [file, dataset] = h5::parse_dataset_spec(spec);
  if (dataset.empty()) throw InputError(detail::concat(flag, " '", spec, "': name the dataset as FILE.h5:/dataset"));
  const h5::File f = h5::File::open(file);
  const Shape shape = f.shape(dataset);
  if (shape.size() != 2 || shape[0] != rows.total)
    throw InputError(concat(flag, " '", spec, "' has shape ", shape_to_string(shape), ", expected ", rows.total,
                            " rows x columns"));
  return f.read_rows<double>(dataset, rows.first, rows.count).matrix(1);
}

Eigen::MatrixXd read_matrix_spec(const std::string& spec, const std::string& flag, const std::string& default_dataset) {
  auto [file, dataset] = h5::parse_dataset_spec(spec);
  if (dataset.empty()) dataset = default_dataset;
  if (dataset.empty())
    throw InputError(detail::concat(flag, " '", spec, "': name the dataset as FILE.h5:/dataset"));
  return h5::File::open(file).read_matrix(dataset);
}

void write_picture(const std::string& path, const Image& img) {
  const bool png = path.size() > 4 && path.substr(path.size() - 4) == ".png";
  if (png) {
    PngOptions po;
    po.srgb = true;
    write_png(path, img, po);
  } else {
    write_image(path, img);
  }
}

std::string sibling_path(const std::string& output, const std::string& suffix) {
  std::filesystem::path p(output);
  const std::string stem = p.stem().string();
  return (p.parent_path() / (stem + "-" + suffix)).string();
}

Image weight_map_montage(const Eigen::MatrixXd& W, int height, int width, bool signed_maps,
                         const std::string& caption_prefix, int columns,
                         const std::vector<std::string>& captions) {
  std::vector<Image> tiles;
  const int factor = std::max(1, 160 / std::max(height, width));
  for (Eigen::Index k = 0; k < W.cols(); ++k) {
    Eigen::MatrixXd map(height, width);
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x) map(y, x) = W(Eigen::Index(y) * width + x, k);
    Image img = signed_maps ? colorize_signed(map) : colorize_gray(map, 0.0, map.maxCoeff());
    const std::string caption =
        std::size_t(k) < captions.size() ? captions[std::size_t(k)] : caption_prefix + std::to_string(k);
    tiles.push_back(with_caption(upscale(img, factor), caption));
  }
  if (columns <= 0) columns = int(std::min<Eigen::Index>(W.cols(), 4));
  return montage(tiles, columns, 6, 1.0f);
}

Image label_map(const std::vector<int>& labels, int clusters, int height, int width) {
  Eigen::MatrixXd map(height, width);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) map(y, x) = labels[std::size_t(y) * width + x];
  const int factor = std::max(1, 320 / std::max(height, width));
  return upscale(colorize_viridis(map, 0, std::max(1, clusters - 1)), factor);
}

Eigen::Vector3d parse_direction(const std::string& text, const std::string& flag) {
  std::vector<double> v;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    try {
      v.push_back(std::stod(item));
    } catch (const std::exception&) {
      throw InputError(concat(flag, " '", text, "': '", item, "' is not a number"));
    }
  }
  if (v.size() == 2) {
    const double t = v[0] * M_PI / 180, p = v[1] * M_PI / 180;
    return {std::sin(t) * std::cos(p), std::sin(t) * std::sin(p), std::cos(t)};
  }
  if (v.size() != 3) throw InputError(concat(flag, " '", text, "': expected x,y,z or theta,phi (degrees)"));
  Eigen::Vector3d d(v[0], v[1], v[2]);
  if (!(d.norm() > 0)) throw InputError(concat(flag, " '", text, "': the direction is zero"));
  return d.normalized();
}

SvbrdfInput load_svbrdf_input(const std::string& file) {
  const datasets::SvbrdfDataset ds = datasets::read_svbrdf(file);
  SvbrdfInput in;
  in.height = int(ds.data.dim(0));
  in.width = int(ds.data.dim(1));
  if (const std::ptrdiff_t bad = ds.data.first_non_finite(); bad >= 0)
    throw InputError(concat("file '", file, "', dataset '/svbrdf': entry ", bad, " is not finite"));
  in.values = ds.data.matrix(2).cast<double>();
  svbrdf_sample_directions(ds.lights, ds.views, in.wi, in.wo);
  in.lights = ds.lights;
  in.views = ds.views;
  if (!ds.weights.empty()) {
    const auto W = ds.weights.matrix(2);
    in.truth_weights = W.cast<double>();
    in.truth_materials = int(W.cols());
    for (Eigen::Index t = 0; t < W.rows(); ++t) {
      Eigen::Index k = 0;
      W.row(t).maxCoeff(&k);
      in.truth_labels.push_back(int(k));
    }
    for (const auto& m : ds.materials) in.truth_names.push_back(m.name);
  }
  return in;
}

void print_json(const nlohmann::json& j) { std::cout << j.dump(2) << std::endl; }

void add_common_flags(CLI::App* app, CommonFlags& flags, bool with_threads) {
  app->add_flag("--json", flags.json, "Print a machine-readable summary (JSON) on stdout");
  app->add_flag("-q,--quiet", flags.quiet, "No progress output");
  if (with_threads)
    app->add_option("--threads", flags.threads, "Threads for OpenMP and BLAS (0 = all cores)")
        ->check(CLI::NonNegativeNumber);
}

}  // namespace aptk::cli
