// The factorizations: truncated SVD / PCA (of arrays and operators), NMF, k-means, ACLS,
// clustered PCA and Tucker, with keyword options named as in the result files' option.<name>.
// SVD, PCA, NMF and k-means also take a dataset by its path, opened as `aptk factor` opens it.
#include "aptk/algorithms/acls.h"
#include "aptk/algorithms/acls_constraints.h"
#include "aptk/algorithms/clustered_pca.h"
#include "aptk/algorithms/kmeans.h"
#include "aptk/algorithms/nmf.h"
#include "aptk/algorithms/svd.h"
#include "aptk/algorithms/tucker.h"
#include "aptk/algorithms/tucker_out_of_core.h"
#include "aptk/acquisition/transport_io.h"
#include "aptk/core/error.h"
#include "common.h"

namespace aptk::python {

using detail::concat;

namespace {

/// "name = default, ..." of an Options struct, for docstrings.
std::string defaults(const OptionValues& v) {
  std::string s;
  for (const auto& [k, d] : v) s += "    " + k + " = " + d + "\n";
  return s;
}

Eigen::MatrixXd history_array(const std::vector<IterationRecord>& h) {
  Eigen::MatrixXd a(Eigen::Index(h.size()), 4);
  for (std::size_t i = 0; i < h.size(); ++i) a.row(Eigen::Index(i)) << h[i].iteration, h[i].objective, h[i].relative_error, h[i].seconds;
  return a;
}

void stopping(Options& p, StoppingRule& stop) {
  p.field("max_iterations", stop.max_iterations).field("tolerance", stop.tolerance)
      .field("time_budget_seconds", stop.time_budget_seconds);
}

constexpr const char* kDatasetDoc =
    "or a dataset by its path (str or os.PathLike: \"file.h5\", \"file.h5:/dataset\", or a transport\n"
    "file), opened as aptk factor opens it: row_axes leading axes as rows (0: from its axes attribute),\n"
    "in memory at its stored precision or, holding more than memory bytes (an int or \"2GiB\"; None: no\n"
    "limit), streamed from the file in blocks.\n";

/// X of svd, pca, nmf and kmeans as an operator: an array (as_operator), or a dataset or
/// transport named by its path (str or os.PathLike, "file.h5" or "file.h5:/dataset"), opened
/// as `aptk factor` opens it (acquisition::open_matrix_source): unfolded with the first
/// `row_axes` axes as rows (0: from its axes attribute, as --row-axes), in memory at its
/// stored precision or, when it holds more than `memory` bytes (an int or a size such as
/// "2GiB"; None: no limit), streamed from the file. `row_major`: in memory as stored, without
/// a transposed copy (k-means reads whole rows).
std::shared_ptr<const LinearOperator> data_operator(const py::object& X, const py::object& memory,
                                                    std::size_t row_axes, bool row_major, const char* what) {
  const auto type_name = [](const py::handle& v) { return py::str(v.get_type().attr("__name__")).cast<std::string>(); };
  if (py::isinstance<py::str>(X) || py::hasattr(X, "__fspath__")) {
    std::size_t bytes = 0;
    if (py::isinstance<py::str>(memory)) {
      bytes = parse_byte_size(memory.cast<std::string>());
    } else if (py::isinstance<py::int_>(memory)) {
      const long long b = memory.cast<long long>();
      if (b <= 0) throw InputError(concat(what, ": memory = ", b, ", expected a positive number of bytes or a size such as \"1GiB\""));
      bytes = std::size_t(b);
    } else if (!memory.is_none()) {
      throw InputError(concat(what, ": memory is a ", type_name(memory), ", expected bytes (an int) or a size such as \"1GiB\""));
    }
    return acquisition::open_matrix_source(path_string(X), {row_axes}, bytes, row_major).op;
  }
  if (!memory.is_none() || row_axes != 0)
    throw InputError(concat(what, ": memory and row_axes apply to a dataset named by its path; X is an array"));
  const py::array a = py::array::ensure(X);
  if (!a) throw InputError(concat(what, ": a ", type_name(X), ", expected an array or a dataset's path"));
  return as_operator(a, what);
}

SvdOptions svd_options(const py::kwargs& kw) {
  SvdOptions o;
  Options("svd")
      .field("rank", o.rank)
      .custom("svd_method", [&](py::handle v) { o.method = parse_svd_method(v.cast<std::string>()); })
      .field("oversampling", o.oversampling)
      .field("power_iterations", o.power_iterations)
      .field("krylov_iterations", o.krylov_iterations)
      .field("krylov_oversampling", o.krylov_oversampling)
      .field("float_sketches", o.float_sketches)
      .field("lanczos_tolerance", o.lanczos_tolerance)
      .field("lanczos_max_iterations", o.lanczos_max_iterations)
      .field("seed", o.seed)
      .field("threads", o.threads)
      .apply(kw);
  return o;
}

Factorization run_svd(const py::object& X, py::object progress, const py::object& memory, std::size_t row_axes,
                      const py::kwargs& kw, bool center) {
  SvdOptions o = svd_options(kw);
  o.center = center;
  const auto A = data_operator(X, memory, row_axes, false, center ? "pca: X" : "svd: X");
  return LongCall(std::move(progress)).run([&](ProgressCallback cb) {
    o.progress = cb;
    return truncated_svd(*A, o);
  });
}

}  // namespace

void bind_factorizations(py::module_& m) {
  py::class_<Factorization>(m, "Factorization", "X ~ W H: W (m x k), H (k x n), the history and the summary.")
      .def_readonly("W", &Factorization::W, "m x k: per-row weights (texels); SVD/PCA: U S; k-means: one-hot labels")
      .def_readonly("H", &Factorization::H, "k x n: per-column factors; SVD/PCA: V^T; k-means: the centres")
      .def_readonly("singular_values", &Factorization::singular_values)
      .def_readonly("explained_variance_ratio", &Factorization::explained_variance_ratio)
      .def_readonly("mean", &Factorization::mean, "PCA: the column means; X ~ W H + 1 mean")
      .def_readonly("labels", &Factorization::labels, "k-means: the cluster of every row")
      .def_readonly("inertia", &Factorization::inertia)
      .def_property_readonly("history", [](const Factorization& f) { return history_array(f.history); },
                             "iterations x 4: iteration, objective, relative error, seconds")
      .def_property_readonly("summary", [](const Factorization& f) { return summary_dict(f.summary); })
      .def("relative_error", [](const Factorization& f, const py::array& X) { return f.relative_error(to_matrix(X, "X")); },
           "||X - (W H + 1 mean)|| / ||X||", py::arg("X"))
      .def("__repr__", [](const Factorization& f) { return "<aptk.Factorization " + f.summary.brief() + ">"; });

  m.def("svd", [](const py::object& X, py::object progress, const py::object& memory, std::size_t row_axes,
                  const py::kwargs& kw) { return run_svd(X, progress, memory, row_axes, kw, false); },
        py::arg("X"), py::kw_only(), py::arg("progress") = py::none(), py::arg("memory") = py::none(),
        py::arg("row_axes") = 0,
        ("Truncated SVD X ~ U_k S_k V_k^T as W = U S, H = V^T (aptk/algorithms/svd.h).\n\n"
         "X: a matrix (contiguous float32 or float64 arrays, C or Fortran order, are used without a copy),\n" +
         std::string(kDatasetDoc) + "Options and their defaults:\n" + defaults(SvdOptions{}.describe()) +
         "progress: None or a callable (stage, done, total, detail) -> bool, False to cancel.")
            .c_str());
  m.def("pca", [](const py::object& X, py::object progress, const py::object& memory, std::size_t row_axes,
                  const py::kwargs& kw) { return run_svd(X, progress, memory, row_axes, kw, true); },
        py::arg("X"), py::kw_only(), py::arg("progress") = py::none(), py::arg("memory") = py::none(),
        py::arg("row_axes") = 0,
        ("PCA: the SVD of X less its column means (kept in .mean). X, memory and row_axes as svd(). Options as svd():\n" +
         defaults(SvdOptions{}.describe()))
            .c_str());

  m.def(
      "nmf",
      [](const py::object& X, py::object progress, const py::object& memory, std::size_t row_axes, const py::kwargs& kw) {
        NmfOptions o;
        Options p("nmf");
        p.field("rank", o.rank)
            .custom("solver", [&](py::handle v) { o.solver = parse_nmf_solver(v.cast<std::string>()); })
            .custom("init", [&](py::handle v) { o.init = parse_nmf_init(v.cast<std::string>()); })
            .field("l1_w", o.l1_w).field("l1_h", o.l1_h).field("l2_w", o.l2_w).field("l2_h", o.l2_h)
            .field("hals_inner_max", o.hals_inner_max).field("hals_inner_ratio", o.hals_inner_ratio)
            .field("seed", o.seed).field("threads", o.threads)
            .custom("initial_w", [&](py::handle v) { o.initial_w = to_matrix(py::array::ensure(v), "initial_w"); })
            .custom("initial_h", [&](py::handle v) { o.initial_h = to_matrix(py::array::ensure(v), "initial_h"); });
        stopping(p, o.stop);
        p.apply(kw);
        if (o.initial_w || o.initial_h) o.init = NmfInit::Custom;
        const auto A = data_operator(X, memory, row_axes, false, "nmf: X");  // float32 stays float32
        return LongCall(std::move(progress)).run([&](ProgressCallback cb) {
          o.progress = cb;
          return nmf(*A, o);
        });
      },
      py::arg("X"), py::kw_only(), py::arg("progress") = py::none(), py::arg("memory") = py::none(),
      py::arg("row_axes") = 0,
      ("Non-negative matrix factorization X ~ W H (aptk/algorithms/nmf.h), HALS or multiplicative updates.\n\n"
       "X: a non-negative matrix; contiguous float32 or float64 arrays (C or Fortran order) are used without\n"
       "a copy, float32 products summed in double; " + std::string(kDatasetDoc) +
       "Options and their defaults (initial_w and initial_h: arrays for init = custom):\n" +
       defaults(NmfOptions{}.describe()))
          .c_str());

  m.def(
      "kmeans",
      [](const py::object& X, py::object progress, const py::object& memory, std::size_t row_axes, const py::kwargs& kw) {
        KmeansOptions o;
        Options p("kmeans");
        p.field("clusters", o.clusters)
            .custom("init", [&](py::handle v) { o.init = parse_kmeans_init(v.cast<std::string>()); })
            .custom("assign", [&](py::handle v) { o.assign = parse_kmeans_assign(v.cast<std::string>()); })
            .field("restarts", o.restarts).field("seed", o.seed).field("threads", o.threads)
            .custom("initial_centers", [&](py::handle v) {
              o.initial_centers = to_matrix(py::array::ensure(v), "initial_centers");
              o.init = KmeansInit::Custom;
            });
        stopping(p, o.stop);
        p.apply(kw);
        // C-order arrays, and datasets in memory, are the points as they lie.
        const auto A = data_operator(X, memory, row_axes, true, "kmeans: X");
        return LongCall(std::move(progress)).run([&](ProgressCallback cb) {
          o.progress = cb;
          return kmeans(*A, o);
        });
      },
      py::arg("X"), py::kw_only(), py::arg("progress") = py::none(), py::arg("memory") = py::none(),
      py::arg("row_axes") = 0,
      ("k-means of the rows of X (aptk/algorithms/kmeans.h): labels, centres as H. A C-order float32 or\n"
       "float64 array is used without a copy (float32 stays float32); " + std::string(kDatasetDoc) +
       "Options and defaults:\n" +
       defaults(KmeansOptions{}.describe()))
          .c_str());

  m.def(
      "acls",
      [](const py::array& X, py::object progress, std::string constraints, py::object lights, py::object views,
         const py::kwargs& kw) {
        AclsOptions o;
        Options p("acls");
        p.field("rank", o.rank).field("sparsity", o.sparsity)
            .custom("sparsity_form", [&](py::handle v) {
              const std::string f = v.cast<std::string>();
              if (f != "l1" && f != "pairwise") throw InputError("AclsOptions::sparsity_form = '" + f + "': must be l1 or pairwise");
              o.sparsity_form = f == "l1" ? SparsityForm::L1 : SparsityForm::PairwiseProducts;
            })
            .custom("init", [&](py::handle v) { o.init = parse_acls_init(v.cast<std::string>()); })
            .field("restarts", o.restarts).field("seed", o.seed).field("threads", o.threads)
            .field("renormalize", o.renormalize)
            .custom("confidence", [&](py::handle v) { o.confidence = to_matrix(py::array::ensure(v), "confidence"); });
        stopping(p, o.stop);
        p.apply(kw);
        const Eigen::MatrixXd A = to_matrix(X, "acls: X");
        std::optional<SampleGrid> grid;
        if (!lights.is_none() && !views.is_none())
          grid = SampleGrid{to_directions(py::array::ensure(lights), "lights"), to_directions(py::array::ensure(views), "views")};
        apply_acls_constraints(constraints, o, grid, A.cols());
        return LongCall(std::move(progress)).run([&](ProgressCallback cb) {
          o.progress = cb;
          return acls(A, o);
        });
      },
      py::arg("X"), py::kw_only(), py::arg("progress") = py::none(), py::arg("constraints") = "",
      py::arg("lights") = py::none(), py::arg("views") = py::none(),
      ("Alternating constrained least squares (aptk/algorithms/acls.h). constraints: the text of\n"
       "aptk factor --constraints (sum=1, sum<=S, w<=U, h<=U, w-free, h-free, fix:K=V, energy[<=B]);\n"
       "energy needs lights and views (L x 3, V x 3). Options and defaults:\n" +
       defaults(AclsOptions{}.describe()))
          .c_str());

  py::class_<ClusteredPcaResult>(m, "ClusteredPca", "x_t ~ means[c] + coefficients[t] bases[c], c = labels[t].")
      .def_readonly("labels", &ClusteredPcaResult::labels)
      .def_readonly("means", &ClusteredPcaResult::means)
      .def_readonly("bases", &ClusteredPcaResult::bases)
      .def_readonly("coefficients", &ClusteredPcaResult::coefficients)
      .def_readonly("relative_error", &ClusteredPcaResult::relative_error)
      .def_readonly("storage", &ClusteredPcaResult::storage)
      .def("reconstruct", &ClusteredPcaResult::reconstruct)
      .def_property_readonly("summary", [](const ClusteredPcaResult& r) { return summary_dict(r.summary); });
  m.def(
      "clustered_pca",
      [](const py::array& X, py::object progress, const py::kwargs& kw) {
        ClusteredPcaOptions o;
        Options("clustered_pca").field("clusters", o.clusters).field("rank", o.rank).field("threads", o.threads)
            .field("restarts", o.kmeans.restarts).field("seed", o.kmeans.seed).apply(kw);
        const Eigen::MatrixXd A = to_matrix(X, "clustered_pca: X");
        return LongCall(std::move(progress)).run([&](ProgressCallback cb) {
          o.progress = cb;
          return clustered_pca(A, o);
        });
      },
      py::arg("X"), py::kw_only(), py::arg("progress") = py::none(),
      "Clustered (local) PCA, k-means then a PCA per cluster. Options: clusters (8), rank (4), restarts, seed, threads.");

  py::class_<TuckerModel>(m, "TuckerModel", "T ~ core x_1 U_1 ... x_N U_N")
      .def_property_readonly("core",
                             [](const TuckerModel& t) {
                               std::vector<py::ssize_t> shape(t.core.shape().begin(), t.core.shape().end());
                               return py::array_t<double>(shape, t.core.data());
                             })
      .def_readonly("factors", &TuckerModel::factors)
      .def_readonly("axes", &TuckerModel::axes)
      .def("reconstruct", [](const TuckerModel& t) {
        const Tensor<double> r = t.reconstruct();
        std::vector<py::ssize_t> shape(r.shape().begin(), r.shape().end());
        return py::array_t<double>(shape, r.data());
      });
  py::class_<TuckerResult>(m, "TuckerResult")
      .def_readonly("model", &TuckerResult::model)
      .def_readonly("singular_values", &TuckerResult::singular_values)
      .def_readonly("relative_error", &TuckerResult::relative_error)
      .def_property_readonly("history", [](const TuckerResult& r) { return history_array(r.history); })
      .def_property_readonly("summary", [](const TuckerResult& r) { return summary_dict(r.summary); });
  m.def(
      "tucker",
      [](const py::array& T, py::object progress, std::vector<std::string> axes, const py::kwargs& kw) {
        TuckerOptions o;
        Options p("tucker");
        p.custom("method", [&](py::handle v) { o.method = parse_tucker_method(v.cast<std::string>()); })
            .field("ranks", o.ranks).field("tolerance", o.tolerance).field("mode_order", o.mode_order)
            .field("threads", o.threads).field("sweeps", o.stop.max_iterations)
            .custom("mode_svd", [&](py::handle v) { o.mode_svd.method = parse_svd_method(v.cast<std::string>()); })
            .field("mode_svd_power_iterations", o.mode_svd.power_iterations)
            .field("mode_svd_krylov_iterations", o.mode_svd.krylov_iterations)
            .field("mode_svd_oversampling", o.mode_svd.oversampling)
            .field("mode_svd_krylov_oversampling", o.mode_svd.krylov_oversampling).field("mode_svd_seed", o.mode_svd.seed)
            .field("mode_svd_float_sketches", o.mode_svd.float_sketches);
        p.apply(kw);
        // float32 arrays stay float32 (the decomposition reads them as stored); others become double.
        auto run = [&](auto scalar) {
          using S = decltype(scalar);
          const auto c = numeric_array<S>(T, "tucker: T");
          Shape shape(c.shape(), c.shape() + c.ndim());
          Tensor<S> tensor(shape, std::vector<S>(c.data(), c.data() + c.size()), axes);
          return LongCall(std::move(progress)).run([&](ProgressCallback cb) {
            o.progress = cb;
            return tucker(tensor, o);
          });
        };
        if (py::isinstance<py::array_t<float>>(T)) return run(float());
        return run(double());
      },
      py::arg("T"), py::kw_only(), py::arg("progress") = py::none(), py::arg("axes") = std::vector<std::string>{},
      ("Tucker decomposition of an N-D array (aptk/algorithms/tucker.h): method hosvd, sthosvd, hooi, ntucker;\n"
       "ranks (one per mode) or tolerance; mode_order; sweeps; threads; mode_svd = exact (Gram matrices) or krylov,\n"
       "randomized, lanczos, auto (the randomized HOSVD: a truncated SVD of each unfolding, needs ranks) with\n"
       "mode_svd_power_iterations, mode_svd_krylov_iterations, mode_svd_oversampling (randomized),\n"
       "mode_svd_krylov_oversampling (krylov), mode_svd_seed, mode_svd_float_sketches (float32: the range finders'\n"
       "products in float chunks; False sums them in double). Defaults:\n" + defaults(TuckerOptions{}.describe()))
          .c_str());
}

}  // namespace aptk::python
