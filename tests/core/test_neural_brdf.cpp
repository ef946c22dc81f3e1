// Neural BRDFs (Sztrajman et al. 2021): the published network evaluated exactly,
// malformed files rejected with their key, and the shared measured set checked
// against the authors' float64 reference values.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <sstream>

#include "aptk/core.h"
#include "../test_util.h"

namespace aptk {
namespace {

using Eigen::Index;

/// A network whose value is known in closed form: the first hidden layer copies
/// x's six entries and their negatives (relu keeps each sign's part), the second
/// sums h_z and d_z into unit 0, the last maps it to log-space RGB with
/// gains (1, 2, 3) and biases (0.1, 0.2, 0.3). So f = exp(g (cos th + cos td) + b) - 1.
std::string planted_json() {
  std::ostringstream s;
  auto row = [&](auto value, int n) {
    s << "[";
    for (int i = 0; i < n; ++i) s << (i ? "," : "") << value(i);
    s << "]";
  };
  auto matrix = [&](auto value, int rows, int cols) {
    s << "[";
    for (int r = 0; r < rows; ++r) {
      if (r) s << ",";
      row([&](int c) { return value(r, c); }, cols);
    }
    s << "]";
  };
  const int H = 21;
  s << R"({"sets": {"planted": {"closed_form": {"W1": )";
  matrix([](int r, int c) { return c == r ? 1.0 : (c == r + 6 ? -1.0 : 0.0); }, 6, H);
  s << R"(, "b1": )";
  row([](int) { return 0.0; }, H);
  s << R"(, "W2": )";
  // x entries 2 (h_z) and 5 (d_z) are positive above the horizon: hidden units 2 and 5.
  matrix([](int r, int c) { return c == 0 && (r == 2 || r == 5) ? 1.0 : 0.0; }, H, H);
  s << R"(, "b2": )";
  row([](int) { return 0.0; }, H);
  s << R"(, "W3": )";
  matrix([](int r, int c) { return r == 0 ? double(c + 1) : 0.0; }, H, 3);
  s << R"(, "b3": [0.1, 0.2, 0.3]}}}})";
  return s.str();
}

std::string write_temp(const std::string& name, const std::string& text) {
  const std::string path = (std::filesystem::temp_directory_path() / name).string();
  std::ofstream(path) << text;
  return path;
}

TEST(NeuralBrdf, EvaluatesThePublishedNetworkExactly) {
  const std::string path = write_temp("aptk_neural_planted.json", planted_json());
  const auto all = read_neural_brdfs(path);
  ASSERT_EQ(all.size(), 1u);
  EXPECT_EQ(all[0].set, "planted");
  EXPECT_EQ(all[0].material, "closed_form");
  const NeuralBrdf& f = *all[0].brdf;
  for (double th : {0.0, 0.3, 1.2})
    for (double td : {0.1, 0.7, 1.4})
      for (double pd : {0.0, 1.0, 2.5}) {
        const HalfDiff hd{th, 0.4, td, pd};
        const Eigen::Vector3d y = f.network(hd);
        for (int c = 0; c < 3; ++c)
          EXPECT_NEAR(y(c), std::exp((c + 1) * (std::cos(th) + std::cos(td)) + 0.1 * (c + 1)) - 1, 1e-12);
        // eval from directions agrees with the angles (phi_h does not matter).
        const auto [wi, wo] = from_half_diff(hd);
        if (wi.z() > 0 && wo.z() > 0) EXPECT_LT((f.eval(wi, wo) - y).norm(), 1e-9 * y.norm());
      }
  // Below the horizon the fit means nothing: zero.
  EXPECT_EQ(f.eval(Eigen::Vector3d(0, 0.6, -0.8), Eigen::Vector3d::UnitZ()), Eigen::Vector3d::Zero());
  // load_brdf names it by FILE.json:MATERIAL, SET/MATERIAL, or the file alone (one material).
  for (const std::string& spec : {path + ":closed_form", path + ":planted/closed_form", path}) {
    const BrdfPtr b = load_brdf(spec);
    EXPECT_NEAR(b->eval(Eigen::Vector3d(Eigen::Vector3d::UnitZ()), Eigen::Vector3d(Eigen::Vector3d::UnitZ()))(0), std::exp(2.1) - 1, 1e-9) << spec;
  }
  std::filesystem::remove(path);
}

TEST(NeuralBrdf, MalformedFilesNameTheirKey) {
  std::string text = planted_json();
  auto expect_error = [](const std::string& body, const std::string& needle) {
    const std::string path = write_temp("aptk_neural_bad.json", body);
    try {
      read_neural_brdfs(path);
      ADD_FAILURE() << "accepted: " << needle;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
    std::filesystem::remove(path);
  };
  expect_error("{\"sets\": ", "not JSON");
  expect_error("{\"materials\": {}}", "has no 'sets'");
  std::string no_b3 = text;
  no_b3.replace(no_b3.find(", \"b3\""), std::string(", \"b3\": [0.1, 0.2, 0.3]").size(), "");
  expect_error(no_b3, "planted/closed_form: has no 'b3'");
  std::string short_b3 = text;
  short_b3.replace(short_b3.find("[0.1, 0.2, 0.3]"), 15, "[0.1, 0.2]");
  expect_error(short_b3, "b3 is 2 x 1, expected 3 x 1");
  const std::string path = write_temp("aptk_neural_name.json", text);
  try {
    load_brdf(path + ":velvet");
    ADD_FAILURE() << "accepted a missing material";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no material 'velvet'; it holds planted/closed_form"), std::string::npos)
        << e.what();
  }
  std::filesystem::remove(path);
}

TEST(NeuralBrdf, MatchesTheAuthorsReferenceOnTheMeasuredSet) {
  const std::string root = test::real_data("measured-brdfs");
  if (root.empty()) GTEST_SKIP() << "measured BRDFs not found (set APTK_REAL_DATA to a folder with measured-brdfs/)";
  const auto all = read_neural_brdfs(root + "/nbrdf_rgl_nielsen.json");
  EXPECT_EQ(all.size(), 59u);
  std::ifstream csv(root + "/reference_evaluations.csv");
  std::string line;
  std::getline(csv, line);  // set,material,theta_h,theta_d,phi_d,hx..dz,brdf_r,brdf_g,brdf_b
  int checked = 0;
  double worst = 0;
  while (std::getline(csv, line)) {
    std::stringstream ss(line);
    std::string set, material, cell;
    std::getline(ss, set, ',');
    std::getline(ss, material, ',');
    std::vector<double> v;
    while (std::getline(ss, cell, ',')) v.push_back(std::stod(cell));
    ASSERT_EQ(v.size(), 12u) << line;
    const auto net = read_neural_brdf(root + "/nbrdf_rgl_nielsen.json", set + "/" + material);
    const Eigen::Vector3d y = net->network({v[0], 0.0, v[1], v[2]});
    for (int c = 0; c < 3; ++c) {
      const double want = v[9 + std::size_t(c)];
      worst = std::max(worst, std::abs(y(c) - want) / std::max(std::abs(want), 1e-6));
    }
    ++checked;
  }
  EXPECT_EQ(checked, 60);
  EXPECT_LT(worst, 1e-10) << "worst relative difference from the reference evaluations";
}

}  // namespace
}  // namespace aptk
