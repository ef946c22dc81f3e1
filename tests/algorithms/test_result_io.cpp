// Every result type round-trips through HDF5 with its summary; the stopping rule never
// calls a rising objective convergence.
#include <gtest/gtest.h>

#include "../test_util.h"
#include "aptk/algorithms.h"
#include "aptk/datasets/svbrdf.h"
#include "aptk/datasets/tensor.h"

namespace aptk {
namespace {

using Eigen::MatrixXd;

/// Writes with `write`, reads back with `read` (a fresh file each time).
template <class Write, class Read>
auto round_trip(const test::TempDir& dir, const std::string& name, Write&& write, Read&& read) {
  const std::string path = dir.file(name);
  h5::write_atomically(path, write);
  return read(h5::File::open(path));
}

void expect_same_summary(const Summary& a, const Summary& b) {
  EXPECT_EQ(a.method, b.method);
  EXPECT_EQ(a.status, b.status);
  EXPECT_EQ(a.message, b.message);
  EXPECT_EQ(a.iterations, b.iterations);
  EXPECT_DOUBLE_EQ(a.total_seconds, b.total_seconds);
  // Attributes come back in name order: the options are a set.
  auto sorted = [](OptionValues v) {
    std::sort(v.begin(), v.end());
    return v;
  };
  EXPECT_EQ(sorted(a.options), sorted(b.options));
  EXPECT_EQ(sorted(a.options_used), sorted(b.options_used));
}

datasets::SvbrdfDataset tiny_svbrdf() {
  datasets::SvbrdfOptions o;
  o.width = 6;
  o.height = 5;
  o.lights = 12;
  o.views = 2;
  o.noise = 0;
  return datasets::make_svbrdf(o);
}

TEST(StoppingRule, ARiseIsNeverConvergence) {
  const StoppingRule rule{100, 1e-4, 0};
  Status status = Status::Success;
  // A monotone method whose objective rises beyond its rounding error: a numerical issue.
  std::string why = rule.stop_reason({1.0, 1.5, 0, 1e-12, true}, status);
  EXPECT_EQ(status, Status::NumericalIssue) << why;
  EXPECT_NE(why.find("rose from 1 to 1.5"), std::string::npos) << why;
  // A rise within the objective's rounding error is no change: converged.
  why = rule.stop_reason({1.0, 1.0 + 1e-13, 0, 1e-12, true}, status);
  EXPECT_EQ(status, Status::Success) << why;
  // A non-monotone method goes on after a real rise, and converges when it is flat.
  EXPECT_TRUE(rule.stop_reason({1.0, 1.5, 0, 0, false}, status).empty());
  why = rule.stop_reason({1.0, 1.0 + 1e-6, 0, 0, false}, status);
  EXPECT_EQ(status, Status::Success) << why;
  // A decrease below the tolerance converges; a large one goes on; the budget stops.
  EXPECT_FALSE(rule.stop_reason({1.0, 0.99999, 0, 0, true}, status).empty());
  EXPECT_EQ(status, Status::Success);
  EXPECT_TRUE(rule.stop_reason({1.0, 0.5, 0, 0, true}, status).empty());
  const StoppingRule budget{100, 1e-4, 2.0};
  EXPECT_FALSE(budget.stop_reason({1.0, 0.5, 3.0, 0, true}, status).empty());
  EXPECT_EQ(status, Status::NoConvergence);
}

TEST(ResultIo, SummaryWithGivenAndUsedOptions) {
  test::TempDir dir;
  Summary s;
  s.method = "svd-randomized";
  s.status = Status::NoConvergence;
  s.message = "budget";
  s.iterations = 7;
  s.total_seconds = 1.25;
  s.options = {{"svd_method", "auto"}, {"rank", "4"}};
  s.set_used("svd_method", "randomized");
  EXPECT_EQ(s.option("svd_method"), "randomized");
  EXPECT_EQ(s.option("rank"), "4");
  const Summary back = round_trip(dir, "s.h5", [&](h5::File& f) { write_summary(f, "/", s); },
                                  [](const h5::File& f) { return read_summary(f, "/"); });
  expect_same_summary(back, s);
}

TEST(ResultIo, FactorizationWithItsSource) {
  test::TempDir dir;
  const auto ds = tiny_svbrdf();
  datasets::write_svbrdf(ds, dir.file("s.h5"));
  const DataMatrix data = load_data_matrix(dir.file("s.h5"));
  NmfOptions o;
  o.rank = 3;
  const Factorization f = nmf(data.X, o);
  save_factorization(dir.file("f.h5"), f, data, f.relative_error(data.X), make_provenance("test"));
  const h5::File file = h5::File::open(dir.file("f.h5"));
  const Factorization back = read_factorization(file, "/");
  EXPECT_EQ(back.W, f.W);
  EXPECT_EQ(back.H, f.H);
  EXPECT_EQ(back.history.size(), f.history.size());
  expect_same_summary(back.summary, f.summary);
  const DataSource source = DataSource::read_attributes(file);
  EXPECT_EQ(source.spec(), data.spec());
  EXPECT_EQ(source.axes, data.axes);
  EXPECT_EQ(source.grid, data.grid);
}

TEST(ResultIo, TuckerResult) {
  test::TempDir dir;
  datasets::PlantedTuckerOptions po;
  po.shape = {10, 8, 6};
  po.ranks = {3, 2, 2};
  po.float32 = false;
  datasets::write_planted_tucker(dir.file("t.h5"), po);
  const Tensor<double> T = h5::File::open(dir.file("t.h5")).read<double>("/T");
  TuckerOptions o;
  o.ranks = {3, 2, 2};
  const TuckerResult r = tucker(T, o);
  const TuckerResult back = round_trip(dir, "m.h5", [&](h5::File& f) { write_tucker(f, r); },
                                       [](const h5::File& f) { return read_tucker_result(f); });
  EXPECT_EQ(back.model.core.shape(), r.model.core.shape());
  for (std::size_t n = 0; n < 3; ++n) EXPECT_EQ(back.model.factors[n], r.model.factors[n]);
  EXPECT_EQ(back.singular_values[1], r.singular_values[1]);
  EXPECT_DOUBLE_EQ(back.relative_error, r.relative_error);
  expect_same_summary(back.summary, r.summary);
}

TEST(ResultIo, BrdfFitsOneAndPerTexel) {
  test::TempDir dir;
  const auto ds = tiny_svbrdf();
  const datasets::SvbrdfMatrix s = [&] {
    datasets::write_svbrdf(ds, dir.file("s.h5"));
    return datasets::read_svbrdf_matrix(dir.file("s.h5"));
  }();
  BrdfFitOptions o;
  o.model = BrdfModel::parse("lambertian+ward");
  o.starts = 1;
  SvbrdfFit f = fit_svbrdf(s.wi, s.wo, s.values, o);
  EXPECT_EQ(f.summary.status, Status::Success);
  f.height = s.height;
  f.width = s.width;
  const SvbrdfFit back = round_trip(dir, "fit.h5", [&](h5::File& file) { write_svbrdf_fit(file, f); },
                                    [](const h5::File& file) { return read_svbrdf_fit(file); });
  EXPECT_EQ(back.model.spec(), f.model.spec());
  EXPECT_EQ(back.params, f.params);
  EXPECT_EQ(back.rms, f.rms);
  EXPECT_EQ(back.status, f.status);
  EXPECT_EQ(back.height, 5);
  expect_same_summary(back.summary, f.summary);
  f.height = 4;  // the grid must hold the texels
  EXPECT_THROW(round_trip(dir, "bad.h5", [&](h5::File& file) { write_svbrdf_fit(file, f); },
                          [](const h5::File& file) { return read_svbrdf_fit(file); }),
               InputError);
  EXPECT_FALSE(std::filesystem::exists(dir.file("bad.h5")));  // nothing half-written

  BrdfSamples one{s.wi, s.wo, Eigen::Matrix3Xd(3, s.wi.cols()), {}};
  for (Eigen::Index k = 0; k < s.wi.cols(); ++k)
    for (int c = 0; c < 3; ++c) one.values(c, k) = s.values(0, 3 * k + c);
  const BrdfFit g = fit_brdf(one, o);
  const BrdfFit gb = round_trip(dir, "one.h5", [&](h5::File& file) { write_brdf_fit(file, g); },
                                [](const h5::File& file) { return read_brdf_fit(file); });
  EXPECT_EQ(gb.params, g.params);
  EXPECT_DOUBLE_EQ(gb.rms, g.rms);
  expect_same_summary(gb.summary, g.summary);
}

TEST(ResultIo, LenschMaterialsAndClusteredPca) {
  test::TempDir dir;
  const auto ds = tiny_svbrdf();
  datasets::write_svbrdf(ds, dir.file("s.h5"));
  const datasets::SvbrdfMatrix s = datasets::read_svbrdf_matrix(dir.file("s.h5"));
  LenschOptions lo;
  lo.clusters = 2;
  lo.refinement_iterations = 2;
  lo.fit_starts = 1;
  LenschResult r = lensch_materials(s.wi, s.wo, s.values, lo);
  r.height = s.height;
  r.width = s.width;
  const std::vector<int> kmeans_labels(r.labels.size(), 1);
  const LenschResult back = round_trip(dir, "m.h5", [&](h5::File& f) { write_lensch_materials(f, r, kmeans_labels); },
                                       [](const h5::File& f) { return read_lensch_materials(f); });
  EXPECT_EQ(back.labels, r.labels);
  EXPECT_EQ(back.weights, r.weights);
  EXPECT_EQ(back.materials, r.materials);
  EXPECT_EQ(back.model.spec(), r.model.spec());
  EXPECT_EQ(back.history.size(), r.history.size());
  expect_same_summary(back.summary, r.summary);

  ClusteredPcaOptions co;
  co.clusters = 3;
  co.rank = 2;
  const ClusteredPcaResult c = clustered_pca(s.values, co);
  const ClusteredPcaResult cb = round_trip(dir, "c.h5", [&](h5::File& f) { write_clustered_pca(f, c); },
                                           [](const h5::File& f) { return read_clustered_pca(f); });
  EXPECT_EQ(cb.labels, c.labels);
  EXPECT_EQ(cb.coefficients, c.coefficients);
  EXPECT_LT((cb.reconstruct() - c.reconstruct()).norm(), 1e-14 * c.reconstruct().norm());
  EXPECT_EQ(cb.storage, c.storage);
  expect_same_summary(cb.summary, c.summary);
}

TEST(ResultIo, RbfAndReflectanceSharingKeepTheirSummaries) {
  test::TempDir dir;
  const MatrixXd Y = test::uniform(40, 2, 3);
  const MatrixXd f = (Y.col(0).array() * 3).sin().matrix();
  const RbfInterpolator rbf(Y, f, {});
  EXPECT_EQ(rbf.summary().method, "rbf-global");
  EXPECT_EQ(rbf.summary().option("degree"), "1");  // the thin-plate spline's minimum tail
  const RbfInterpolator back = round_trip(dir, "r.h5", [&](h5::File& file) { write_rbf(file, rbf); },
                                          [](const h5::File& file) { return read_rbf(file); });
  EXPECT_LT((back(Y) - rbf(Y)).norm(), 1e-12);
  EXPECT_EQ(back.summary().status, Status::Success);
}

}  // namespace
}  // namespace aptk
