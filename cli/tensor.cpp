// aptk tensor / aptk reconstruct: Tucker decompositions in and out of core.
#include <cmath>
#include <iostream>
#include <sstream>

#include "aptk/algorithms.h"
#include "aptk/core.h"
#include "common.h"
#include "progress_bar.h"
#include "verbs.h"

namespace aptk::cli {

namespace {

struct TensorArgs {
  std::string input, output, ranks, method = "sthosvd", memory, order, scratch, mode_svd = "exact";
  double tol = 0;
  int sweeps = 50;
  int power_iters = TuckerOptions::default_mode_svd().power_iterations;
  int krylov_iters = TuckerOptions::default_mode_svd().krylov_iterations;
  int oversampling = TuckerOptions::default_mode_svd().oversampling;
  int krylov_oversampling = TuckerOptions::default_mode_svd().krylov_oversampling;
  bool double_sketches = false;
  bool no_pictures = false;
  CommonFlags common;
};

Image slice_picture(const Tensor<double>& slice, double scale) {
  // y, x [, channel]: gray or RGB, exposure scaled to `scale`.
  const int h = int(slice.dim(0)), w = int(slice.dim(1)), c = slice.order() > 2 ? int(slice.dim(2)) : 1;
  Image img(w, h, c == 3 ? 3 : 1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int k = 0; k < img.channels; ++k)
        img.at(x, y, k) = float(slice[(std::size_t(y) * w + x) * c + k] / scale);
  return img;
}

/// Original against reconstruction for a few settings of the non-image axes of y,x,... data
/// (OUT-reconstruction.png); nothing for other data.
template <class S>
std::optional<Image> reconstruction_picture(const Tensor<S>& T, const TuckerResult& r) {
  const Shape& shape = T.shape();
  const auto& ax = r.model.axes;
  if (!(ax.size() >= 3 && ax[0] == "y" && ax[1] == "x")) return std::nullopt;
  const std::size_t N = ax.size();
  const bool rgb = ax.back() == "channel" && shape.back() == 3;
  std::vector<Image> tiles;
  const double scale = std::max(1e-12, T.values().empty() ? 1.0 : double(*std::max_element(T.values().begin(), T.values().end())));
  for (int pick = 0; pick < 3; ++pick) {
    std::vector<long> fixed(N, -1);
    std::string label;
    for (std::size_t n = 2; n < N; ++n) {
      if (rgb && n == N - 1) continue;
      fixed[n] = long((pick * (shape[n] - 1)) / 2);
      label += (label.empty() ? "" : " ") + ax[n] + "=" + std::to_string(fixed[n]);
    }
    const Tensor<double> rec = r.model.reconstruct_slice(fixed);
    // The original slice, gathered from the tensor.
    Tensor<double> orig(rec.shape());
    const Shape strides = T.strides();
    const std::size_t H = shape[0], W = shape[1], C = rgb ? 3 : 1;
    for (std::size_t y = 0; y < H; ++y)
      for (std::size_t x = 0; x < W; ++x)
        for (std::size_t c = 0; c < C; ++c) {
          std::size_t off = y * strides[0] + x * strides[1];
          for (std::size_t n = 2; n < N; ++n) off += (fixed[n] >= 0 ? std::size_t(fixed[n]) : c) * strides[n];
          orig[(y * W + x) * C + c] = T[off];
        }
    tiles.push_back(with_caption(upscale(slice_picture(orig, scale), 2), "original " + label));
    tiles.push_back(with_caption(upscale(slice_picture(rec, scale), 2), "Tucker"));
  }
  return montage(tiles, 2, 6, 1.0f);
}

/// The singular values of every mode (OUT-spectra.png).
Image spectra_plot(const TuckerResult& r) {
  std::vector<PlotSeries> series;
  for (std::size_t n = 0; n < r.singular_values.size(); ++n) {
    const auto& s = r.singular_values[n];
    if (s.size() == 0 || !(s(0) > 0)) continue;
    PlotSeries p;
    p.label = (r.model.axes.size() == r.singular_values.size() ? r.model.axes[n] : "mode " + std::to_string(n)) +
              " (rank " + std::to_string(r.model.factors[n].cols()) + ")";
    for (Eigen::Index i = 0; i < s.size(); ++i) {
      p.x.push_back(double(i + 1));
      p.y.push_back(std::max(s(i) / s(0), 1e-17));
    }
    p.markers = s.size() <= 40;
    series.push_back(p);
  }
  PlotOptions o;
  o.title = r.summary.method.find("hosvd") != std::string::npos && r.summary.method.find("sthosvd") == std::string::npos
                ? "Singular values of the mode unfoldings"
                : "Singular values of each mode, as seen by its ST-HOSVD step";
  o.x_label = "index";
  o.y_label = "sigma_i / sigma_1";
  o.log_y = true;
  o.log_x = true;
  return plot(series, o);
}

void print_tucker_summary(const TensorArgs& a, const TuckerResult& r, const Shape& shape, bool streamed,
                          const std::vector<std::string>& pictures) {
  std::string text;
  std::vector<std::size_t> ranks;
  for (auto v : r.model.ranks()) ranks.push_back(v);
  nlohmann::json j = {{"method", r.summary.method}, {"ranks", ranks}, {"relative_error", r.relative_error},
                      {"seconds", r.summary.total_seconds}, {"sweeps", r.summary.iterations},
                      {"storage", r.model.storage()},
                      {"compression_ratio", double(shape_product(shape)) / double(r.model.storage())},
                      {"out_of_core", streamed}, {"processes", world().size()},
                      {"output", a.output}, {"pictures", pictures}};
  text = detail::concat(r.summary.brief(), "\nranks ", nlohmann::json(ranks).dump(), ", relative error ", r.relative_error,
                        ", compression ", j["compression_ratio"].get<double>(), "x\nwrote ", a.output, "\n");
  for (const auto& p : pictures) text += "wrote " + p + "\n";
  report(a.common, j, text);
}

TuckerOptions tucker_options(const TensorArgs& a) {
  TuckerOptions o;
  o.method = parse_tucker_method(a.method);
  if (!a.ranks.empty()) o.ranks = parse_ints(a.ranks, "--ranks");
  o.tolerance = a.tol;
  if (!a.ranks.empty() && a.tol > 0) throw InputError("give --ranks or --tol, not both");
  if (!a.order.empty())
    for (int v : parse_ints(a.order, "--order")) o.mode_order.push_back(std::size_t(std::max(v, 0)));
  o.stop.max_iterations = a.sweeps;
  if (a.mode_svd == "auto" || a.mode_svd == "exact" || a.mode_svd == "lanczos" || a.mode_svd == "randomized" ||
      a.mode_svd == "krylov")
    o.mode_svd.method = parse_svd_method(a.mode_svd);
  else
    throw InputError(detail::concat("--mode-svd '", a.mode_svd, "' is unknown; expected exact, krylov, randomized, lanczos or auto"));
  o.mode_svd.power_iterations = a.power_iters;
  o.mode_svd.krylov_iterations = a.krylov_iters;
  o.mode_svd.oversampling = a.oversampling;
  o.mode_svd.krylov_oversampling = a.krylov_oversampling;
  o.mode_svd.float_sketches = !a.double_sketches;
  o.threads = a.common.threads;
  return o;
}

void write_tucker_file(const std::string& path, const TuckerResult& r, const std::string& file,
                       const std::string& dataset, bool streamed) {
  h5::write_atomically(path, [&](h5::File& f) {
    write_tucker(f, r);
    f.set_attribute("/", "input", file + ":" + dataset);
    f.set_attribute("/", "out_of_core", std::int64_t(streamed));
    write_provenance(f, "/", provenance({file}));
  });
}

/// Distributed ST-HOSVD and HOOI (docs/scaling.md): each process reads its slab of the split
/// mode; every process ends with the same model and rank 0 writes it.
void run_distributed_tensor(const TensorArgs& a, const Communicator& comm) {
  if (!a.memory.empty()) require_one_process("aptk tensor --memory (out of core)");
  std::optional<Outputs> out;
  collectively(comm, [&] {
    if (comm.is_root()) out.emplace(a.output, std::vector<std::string>{a.input});
  });
  const auto file_dataset = h5::parse_dataset_spec(a.input);  // no structured binding: clang 16 cannot capture one with OpenMP
  std::string file = file_dataset.first, dataset = file_dataset.second;
  TuckerOptions o = tucker_options(a);
  ProgressBar bar(a.common.quiet || !comm.is_root());
  o.progress = bar.callback();
  Tensor<double> slab;
  Shape shape;
  collectively(comm, [&] {
    const h5::File in = h5::File::open(file);
    if (dataset.empty()) dataset = default_dataset(in);
    shape = in.shape(dataset);
    const std::size_t mode = distributed_mode(o, shape.size());
    if (shape.size() < 2 || mode >= shape.size()) o.validate(shape);  // the order and mode-order messages
    const RowBlock block = row_block(shape[mode], comm.rank(), comm.size());
    slab = in.read_slab<double>(dataset, mode, block.first, block.count);
    slab.require_finite(in.where(dataset), block.first, mode);
  });
  const TuckerResult r = tucker(slab, o, comm);
  bar.finish();
  require_usable(r.summary);
  collectively(comm, [&] {
    if (!comm.is_root()) return;
    write_tucker_file(out->result(), r, file, dataset, false);
    if (!a.no_pictures) out->map("spectra.png", spectra_plot(r));
    out->commit();
    print_tucker_summary(a, r, shape, false, out->siblings());
  });
}

void run_tensor(const TensorArgs& a) {
  name_flags({{"TuckerOptions::ranks", "--ranks"}, {"TuckerOptions::tolerance", "--tol"},
              {"TuckerOptions::mode_order", "--order"}, {"TuckerOptions::stop.max_iterations", "--sweeps"},
              {"TuckerOptions::method", "--method"}, {"OutOfCoreOptions::memory_bytes", "--memory"},
              {"OutOfCoreOptions::scratch_dir", "--scratch"},
              {"TuckerOptions::mode_svd.method", "--mode-svd"}, {"SvdOptions::power_iterations", "--power-iters"},
              {"SvdOptions::krylov_iterations", "--krylov-iters"}, {"SvdOptions::oversampling", "--oversampling"},
              {"SvdOptions::krylov_oversampling", "--krylov-oversampling"}});
  const Communicator& comm = world();
  if (comm.size() > 1) return run_distributed_tensor(a, comm);
  Outputs out(a.output, {a.input});
  const auto file_dataset = h5::parse_dataset_spec(a.input);  // no structured binding: clang 16 cannot capture one with OpenMP
  std::string file = file_dataset.first, dataset = file_dataset.second;
  TuckerOptions o = tucker_options(a);
  ProgressBar bar(a.common.quiet);
  o.progress = bar.callback();

  const h5::File in = h5::File::open(file);
  if (dataset.empty()) dataset = default_dataset(in);
  const Shape shape = in.shape(dataset);
  TuckerResult r;
  std::optional<Image> picture;
  bool streamed = false;
  if (!a.memory.empty()) {
    OutOfCoreOptions ooc;
    ooc.memory_bytes = parse_byte_size(a.memory);
    ooc.scratch_dir = a.scratch;
    if (shape_product(shape) * sizeof(double) > ooc.memory_bytes / 2) {
      r = tucker_out_of_core(in, dataset, o, ooc);
      streamed = true;
    }
  }
  // float32 (and half) data stay float32 in memory: the decomposition reads them as stored.
  auto in_memory = [&](auto scalar) {
    using S = decltype(scalar);
    const Tensor<S> T = in.read<S>(dataset);
    T.require_finite(in.where(dataset));
    r = tucker(T, o);
    if (!a.no_pictures && usable(r.summary.status)) picture = reconstruction_picture(T, r);
  };
  if (!streamed) {
    const std::string type = in.info(dataset).type;
    if (type == "float32" || type == "float16") in_memory(float());
    else in_memory(double());
  }
  bar.finish();
  require_usable(r.summary);
  write_tucker_file(out.result(), r, file, dataset, streamed);
  if (!a.no_pictures) {
    out.map("spectra.png", spectra_plot(r));
    if (picture) out.picture("reconstruction.png", *picture);
  }
  out.commit();
  print_tucker_summary(a, r, shape, streamed, out.siblings());
}

struct ReconstructArgs {
  std::string model, output, slice;
  CommonFlags common;
};

void run_reconstruct(const ReconstructArgs& a) {
  check_writable_output(a.output, {a.model});
  const h5::File f = h5::File::open(a.model);
  const TuckerModel m = read_tucker(f);
  std::vector<long> fixed(m.order(), -1);
  if (!a.slice.empty()) {
    std::stringstream ss(a.slice);
    std::string item;
    while (std::getline(ss, item, ',')) {
      const auto eq = item.find('=');
      if (eq == std::string::npos) throw InputError("--slice '" + a.slice + "': expected axis=index,...");
      const std::string name = item.substr(0, eq);
      std::size_t n = m.order();
      for (std::size_t k = 0; k < m.axes.size(); ++k)
        if (m.axes[k] == name) n = k;
      if (n == m.order()) {
        try {
          n = std::stoul(name);
        } catch (const std::exception&) {
          n = m.order();
        }
      }
      if (n >= m.order())
        throw InputError("--slice: axis '" + name + "' does not exist; the model's axes are '" +
                         (m.axes.empty() ? std::string("0..") + std::to_string(m.order() - 1) : join_axes(m.axes)) + "'");
      if (fixed[n] >= 0) throw InputError("--slice '" + a.slice + "': axis '" + name + "' is fixed twice");
      const std::string index = item.substr(eq + 1);
      std::size_t used = 0;
      long value = -1;
      try {
        value = std::stol(index, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      const long size = long(m.shape()[n]);
      if (used == 0 || used != index.size() || value < 0 || value >= size)
        throw InputError(detail::concat("--slice '", a.slice, "': index '", index, "' of axis '", name, "' is not in 0..", size - 1));
      fixed[n] = value;
    }
  }
  const Tensor<double> R = m.reconstruct_slice(fixed);
  h5::write_atomically(a.output, [&](h5::File& o) {
    o.write("/T", R);
    o.set_attribute("/", "slice", a.slice);
    write_provenance(o, "/", provenance({a.model}));
  });
  report(a.common, {{"output", a.output}, {"shape", R.shape()}}, "wrote " + a.output + ": " + R.shape_string());
}

}  // namespace

void add_tensor_commands(CLI::App& app) {
  auto a = std::make_shared<TensorArgs>();
  CLI::App* c = app.add_subcommand("tensor", "Tucker decomposition (HOSVD, ST-HOSVD, HOOI, non-negative), in or out of core");
  c->footer("Ranks per mode (--ranks 16,8,8,3) or a target relative error (--tol 1e-3). With --memory SIZE a\n"
            "dataset larger than the budget is streamed from the file in row blocks. Writes the core, the factors\n"
            "and the singular values, OUT-spectra.png, and for y,x,... data OUT-reconstruction.png.\n"
            "In an MPI build, 'mpirun -np N aptk tensor ...' splits ST-HOSVD and HOOI across N processes along the\n"
            "last mode of --order (docs/scaling.md).");
  c->add_option("input", a->input, "IN.h5[:/dataset]")->required();
  c->add_option("-o,--output", a->output, "Output model (HDF5)")->required();
  c->add_option("--ranks", a->ranks, "Ranks per mode, comma separated");
  c->add_option("--tol", a->tol, "Target relative error (instead of --ranks)");
  c->add_option("--method", a->method, "hosvd, sthosvd, hooi or ntucker")->capture_default_str();
  c->add_option("--order", a->order, "ST-HOSVD mode order, e.g. 2,0,1");
  c->add_option("--sweeps", a->sweeps, "HOOI / ntucker sweeps at most")->capture_default_str();
  c->add_option("--mode-svd", a->mode_svd,
                "Each mode's singular vectors: exact (Gram matrix, all singular values), or a truncated SVD of the\n"
                "unfolding (randomized HOSVD, needs --ranks): krylov, randomized, lanczos, auto")
      ->capture_default_str();
  c->add_option("--power-iters", a->power_iters, "--mode-svd randomized: power iterations q")->capture_default_str();
  c->add_option("--krylov-iters", a->krylov_iters, "--mode-svd krylov: blocks q after the first")->capture_default_str();
  c->add_option("--oversampling", a->oversampling, "--mode-svd randomized: oversampling p")->capture_default_str();
  c->add_option("--krylov-oversampling", a->krylov_oversampling, "--mode-svd krylov: block width k + this")
      ->capture_default_str();
  c->add_flag("--double-sketches", a->double_sketches,
              "--mode-svd krylov/randomized on float32 data: sum the range finder's products in double "
              "(the float64 copy's result bit for bit) rather than in float chunks");
  c->add_option("--memory", a->memory, "Memory budget, e.g. 2GiB: stream the data when it does not fit");
  c->add_option("--scratch", a->scratch, "Folder for spilled intermediates (default: system temp)");
  c->add_flag("--no-pictures", a->no_pictures, "Do not write PNG pictures");
  add_common_flags(c, a->common);
  c->callback([a] { run_tensor(*a); });

  auto r = std::make_shared<ReconstructArgs>();
  CLI::App* rc = app.add_subcommand("reconstruct", "Reconstruct a Tucker model, whole or a slice");
  rc->add_option("model", r->model, "MODEL.h5 from aptk tensor")->required();
  rc->add_option("--slice", r->slice, "Fixed indices, e.g. light=3,view=2 (axis names or mode numbers)");
  rc->add_option("-o,--output", r->output, "Output HDF5 (/T)")->required();
  add_common_flags(rc, r->common, false);
  rc->callback([r] { run_reconstruct(*r); });
}

}  // namespace aptk::cli
