// An outside program using the installed aptk: a truncated SVD of a planted rank-3 matrix,
// as a dense matrix and through the operator interface as a CSR matrix; then an H-matrix of
// a kernel solved by GMRES preconditioned with an H-LU, and its H²-matrix; then per-texel Ward fits of planted
// texels by the batched solver; then a float32 tensor's randomized ST-HOSVD against the exact
// one, and ACLS of float32 data against its float64 copy; then symmetric photography of a
// planted two-view coaxial transport, with per-level HDR, through the simulated rig; then
// dual photography of a planted RGB transport (three channels of one structure).
#include <aptk/acquisition.h>
#include <aptk/algorithms.h>

#include <cmath>
#include <cstdio>
#include <filesystem>

int main() {
  const Eigen::MatrixXd X = Eigen::MatrixXd::Random(60, 3) * Eigen::MatrixXd::Random(3, 40);
  aptk::SvdOptions options;
  options.rank = 3;
  const aptk::Factorization f = aptk::truncated_svd(X, options);
  const double err = f.relative_error(X);
  std::printf("%s, relative error %.3g\n", f.summary.brief().c_str(), err);
  if (err > 1e-10) return 1;
  const aptk::SparseOperator S{aptk::SparseOperator::Csr(X.sparseView())};
  const aptk::Factorization g = aptk::truncated_svd(S, options);
  std::printf("%s (%s)\n", g.summary.brief().c_str(), S.describe().c_str());
  if ((g.singular_values - f.singular_values).norm() > 1e-10 * f.singular_values(0)) return 1;
  std::printf("singular values recovered\n");
  const Eigen::MatrixXd pts = aptk::unit_grid(16);
  const aptk::KernelOracle K(pts, pts, aptk::Kernel::Exponential, 0.1);
  aptk::HMatrixOptions ho;
  ho.eps = 1e-8;
  const aptk::HMatrix H = aptk::HMatrix::from_oracle(K, aptk::cluster_points(pts, 16), aptk::cluster_points(pts, 16), ho);
  aptk::HSolveOptions so;
  so.shift = 0.01;
  const Eigen::VectorXd b = Eigen::VectorXd::Ones(H.rows());
  const aptk::HSolveResult r = aptk::hmatrix_solve(H, b, so);
  std::printf("%s\n", r.summary.brief().c_str());
  if (!(r.relative_residual < 1e-7)) return 1;
  const aptk::H2Matrix A = aptk::H2Matrix::from_hmatrix(H, {1e-6});
  const double difference = A.relative_difference(H);
  std::printf("%s: %.3g from the H-matrix\n", A.summary().message.c_str(), difference);
  if (!(difference < 1e-6) || A.storage() > H.storage()) return 1;
  {  // the H² file, written and read back through the installed headers
    const std::string path = (std::filesystem::temp_directory_path() / "aptk-consumer-h2.h5").string();
    {
      aptk::h5::File f = aptk::h5::File::create(path);
      aptk::write_h2matrix(f, A);
    }
    const aptk::H2Matrix back = aptk::read_h2matrix(aptk::h5::File::open(path));
    const Eigen::VectorXd x = Eigen::VectorXd::LinSpaced(A.cols(), -1, 1);
    std::filesystem::remove(path);
    if (back.apply(x) != A.apply(x)) return 1;
    std::printf("H² file round trip: the same product\n");
  }
  {  // H-arithmetic: H H against H (H x)
    aptk::HArithmeticOptions ao;
    ao.eps = 1e-8;
    const aptk::HMatrix P = aptk::multiply(H, H, ao);
    const Eigen::VectorXd x = Eigen::VectorXd::LinSpaced(H.cols(), -1, 1);
    const Eigen::VectorXd hhx = H.apply(Eigen::VectorXd(H.apply(x)));
    const double e = (P.apply(x) - hhx).norm() / hhx.norm();
    std::printf("H H in H-arithmetic: %.3g from H (H x)\n", e);
    if (!(e < 1e-6)) return 1;
  }

  Eigen::Matrix3Xd lights(3, 8), views(3, 4), wi, wo;
  for (int k = 0; k < 8; ++k) lights.col(k) << 0.6 * std::cos(0.8 * k), 0.6 * std::sin(0.8 * k), 0.8;
  for (int k = 0; k < 4; ++k) views.col(k) << 0.3 * std::cos(1.6 * k + 0.3), 0.3 * std::sin(1.6 * k + 0.3), std::sqrt(0.91);
  aptk::svbrdf_sample_directions(lights, views, wi, wo);
  aptk::BrdfFitOptions fo;
  fo.model = aptk::BrdfModel::parse("lambertian+ward");
  Eigen::MatrixXd values(3, 3 * wi.cols());
  for (int t = 0; t < 3; ++t) {
    const std::vector<double> p = {0.3 + 0.1 * t, 0.2, 0.1, 0.05, 0.05 + 0.02 * t, 0.05, 0.1 + 0.05 * t};
    for (Eigen::Index s = 0; s < wi.cols(); ++s) {
      double rgb[3];
      fo.model.eval(p.data(), wi.col(s).data(), wo.col(s).data(), rgb);
      for (int c = 0; c < 3; ++c) values(t, 3 * s + c) = rgb[c];
    }
  }
  const aptk::SvbrdfFit fit = aptk::fit_svbrdf(wi, wo, values, fo);
  std::printf("%s\n", fit.summary.brief().c_str());
  if (!(fit.rms.maxCoeff() < 1e-8)) return 1;

  aptk::Tensor<float> T({160, 6, 5});
  for (std::size_t i = 0; i < T.size(); ++i) T[i] = float(std::sin(0.01 * double(i)) + 0.5 * std::cos(0.37 * double(i % 30)));
  aptk::TuckerOptions to;
  to.ranks = {2, 3, 3};
  const aptk::TuckerResult exact = aptk::tucker(T, to);
  to.mode_svd.method = aptk::SvdMethod::BlockKrylov;
  to.mode_svd.krylov_iterations = 3;
  const aptk::TuckerResult fast = aptk::tucker(T, to);
  std::printf("%s; %s\n", exact.summary.brief().c_str(), fast.summary.brief().c_str());
  if (!(std::abs(fast.relative_error - exact.relative_error) < 1e-6 * exact.relative_error)) return 1;
  const Eigen::MatrixXf V = (Eigen::MatrixXf::Random(50, 2).cwiseAbs() * Eigen::MatrixXf::Random(2, 12).cwiseAbs());
  aptk::AclsOptions ao;
  ao.rank = 2;
  const aptk::Factorization a32 = aptk::acls(V, ao), a64 = aptk::acls(Eigen::MatrixXd(V.cast<double>()), ao);
  std::printf("%s\n", a32.summary.brief().c_str());
  if (!((a32.W * a32.H - a64.W * a64.H).norm() < 1e-9 * (a64.W * a64.H).norm())) return 1;

  // Two coaxial 8 x 8 views: each pixel's direct light plus a smooth coupling of everything.
  namespace acq = aptk::acquisition;
  const Eigen::Index n = 128;
  Eigen::MatrixXd M = Eigen::MatrixXd::Constant(n, n, 2e-4);
  for (Eigen::Index i = 0; i < n; ++i) M(i, i) += 0.5 + 0.002 * double(i % 7);
  acq::ProjectorDescription pd;
  pd.width = pd.height = 8;
  pd.views = 2;
  acq::CameraDescription cd;
  cd.width = cd.height = 8;
  cd.views = 2;
  cd.bit_depth = 16;
  cd.sensitivity = 20000;
  cd.exposure = 0.2;
  acq::SimulatedRig rig(std::make_shared<const aptk::DenseOperator<double>>(M), pd, cd, acq::SensorModel{}, true);
  acq::SymmetricPhotographyPlanner planner(rig);
  const acq::PerLevelExposure hdr;
  const acq::AcquireReport rep = acq::acquire(planner, rig, nullptr, {}, 0, &hdr);
  const Eigen::VectorXd ones = Eigen::VectorXd::Ones(n);
  const double relit = (planner.hmatrix().apply(ones) - M * ones).norm() / (M * ones).norm();
  std::printf("symmetric photography: %zu patterns, %zu frames lengthened, %zu retaken, relit to %.3g\n", rep.patterns,
              rep.lengthened, rep.recaptured, relit);
  if (!(relit < 0.02) || rep.recaptured != 0 || rig.camera().exposure != cd.exposure) return 1;

  // An RGB camera over an 8 x 8 projector: a reddish direct light, one block of rows per channel.
  Eigen::SparseMatrix<double> C(3 * 64, 64);
  for (int k = 0; k < 3; ++k)
    for (Eigen::Index i = 0; i < 64; ++i) C.insert(k * 64 + i, i) = 0.5 * (1.0 - 0.3 * k);
  acq::ProjectorDescription p1;
  p1.width = p1.height = 8;
  acq::CameraDescription c1 = cd;
  c1.views = 1;
  c1.channels = 3;
  acq::SimulatedRig colour_rig(C, p1, c1, acq::SensorModel{});
  acq::DualPhotographyPlanner dual(p1, c1.values());
  const acq::AcquireReport drep = acq::acquire(dual, colour_rig, nullptr);
  acq::TransportFile t = acq::TransportFile::csr(Eigen::SparseMatrix<double, Eigen::RowMajor>(dual.transport()));
  t.projector_width = t.projector_height = t.camera_width = t.camera_height = 8;
  t.channels = 3;
  t.validate("the RGB transport");
  const Eigen::VectorXd d = t.dual(Eigen::VectorXd::Ones(t.rows()));  // one projector image per channel
  const double red = d.head(64).sum(), blue = d.tail(64).sum();
  std::printf("RGB dual photography: %zu patterns, dual image red %.3g, blue %.3g (planted 32, 12.8)\n", drep.patterns,
              red, blue);
  if (!(std::abs(red / 32 - 1) < 0.02 && std::abs(blue / 12.8 - 1) < 0.02)) return 1;
  return 0;
}
