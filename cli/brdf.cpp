// aptk brdf: convert and resample tabulated BRDFs, check energy conservation.
#include <filesystem>
#include <iostream>

#include "aptk/core.h"
#include "common.h"
#include "verbs.h"

namespace aptk::cli {

using detail::concat;

namespace {
bool is_merl(const std::string& p) { return p.size() > 7 && p.substr(p.size() - 7) == ".binary"; }

void write_table(const BrdfTable& t, const std::string& out, const std::string& input) {
  if (is_merl(out)) {
    write_merl(t, out);
  } else {
    // The input is a file or an analytic model spec; only a file can be hashed.
    const Provenance p = make_provenance(command_line(), std::filesystem::is_regular_file(input)
                                                             ? std::vector<std::string>{input}
                                                             : std::vector<std::string>{});
    write_brdf_table(t, out, &p);
  }
}

struct ConvertArgs {
  std::string input, output;
  CommonFlags common;
};
struct ResampleArgs {
  std::string brdf, output, grid = "90,90,180", mapping = "sqrt";
  CommonFlags common;
};
struct AlbedoArgs {
  std::string brdf;
  std::vector<double> thetas{0, 30, 60, 80};
  int theta_samples = 256, phi_samples = 512;
  CommonFlags common;
};
}  // namespace

void add_brdf_command(CLI::App& app) {
  CLI::App* c = app.add_subcommand("brdf", "Tabulated BRDFs: MERL <-> HDF5, resampling, albedo");
  c->require_subcommand(1);

  auto conv = std::make_shared<ConvertArgs>();
  CLI::App* cv = c->add_subcommand("convert", "Convert between MERL .binary and aptk's HDF5 table");
  cv->add_option("input", conv->input, "IN.binary or IN.h5")->required();
  cv->add_option("-o,--output", conv->output, "OUT.h5 or OUT.binary")->required();
  add_common_flags(cv, conv->common, false);
  cv->callback([conv] {
    check_writable_output(conv->output, {conv->input});
    const BrdfTable t = is_merl(conv->input) ? read_merl(conv->input) : read_brdf_table(conv->input);
    write_table(t, conv->output, conv->input);
    report(conv->common, {{"output", conv->output}}, "wrote " + conv->output);
  });

  auto rs = std::make_shared<ResampleArgs>();
  CLI::App* r = c->add_subcommand("resample", "Sample any BRDF on a half/difference grid");
  r->add_option("--brdf", rs->brdf, "MODEL=p1,... | FILE.binary | TABLE.h5 | FIT.h5")->required();
  r->add_option("--grid", rs->grid, "theta_h,theta_d,phi_d cells")->capture_default_str();
  r->add_option("--mapping", rs->mapping, "theta_h mapping: sqrt (MERL) or linear")->capture_default_str();
  r->add_option("-o,--output", rs->output, "OUT.h5 or OUT.binary")->required();
  add_common_flags(r, rs->common, false);
  r->callback([rs] {
    check_writable_output(rs->output, {rs->brdf});
    HalfDiffGrid g;
    if (std::sscanf(rs->grid.c_str(), "%d,%d,%d", &g.theta_h, &g.theta_d, &g.phi_d) != 3)
      throw InputError("--grid '" + rs->grid + "': expected three integers theta_h,theta_d,phi_d");
    if (rs->mapping != "sqrt" && rs->mapping != "linear")
      throw InputError("--mapping '" + rs->mapping + "': expected sqrt or linear");
    g.mapping = rs->mapping == "sqrt" ? ThetaHMapping::Sqrt : ThetaHMapping::Linear;
    write_table(resample(*load_brdf(rs->brdf), g), rs->output, rs->brdf);
    report(rs->common, {{"output", rs->output}}, "wrote " + rs->output);
  });

  auto al = std::make_shared<AlbedoArgs>();
  CLI::App* a = c->add_subcommand("albedo", "Directional albedo (energy conservation, eq. 1.7) at incident angles");
  a->add_option("--brdf", al->brdf, "The BRDF")->required();
  a->add_option("--theta", al->thetas, "Incident angles in degrees")->capture_default_str();
  a->add_option("--theta-samples", al->theta_samples, "Quadrature nodes in cos(theta)")
      ->check(integer_range(1, 100000, "nodes"))->capture_default_str();
  a->add_option("--phi-samples", al->phi_samples, "Quadrature nodes in phi")
      ->check(integer_range(1, 100000, "nodes"))->capture_default_str();
  add_common_flags(a, al->common, false);
  a->callback([al] {
    const BrdfPtr b = load_brdf(al->brdf);
    AlbedoOptions o{al->theta_samples, al->phi_samples};
    nlohmann::json j = {{"brdf", b->name()}, {"reciprocal", b->reciprocal()}, {"albedo", nlohmann::json::array()}};
    bool conserves = true;
    for (double t : al->thetas)
      if (!(t >= 0 && t < 90)) throw InputError(concat("--theta ", t, ": expected an incident angle in [0, 90) degrees"));
    for (double t : al->thetas) {
      const Eigen::Vector3d wi = from_spherical(t * M_PI / 180, 0);
      const Eigen::Vector3d rho = directional_albedo(*b, wi, o);
      conserves = conserves && rho.maxCoeff() <= 1 + 1e-6;
      j["albedo"].push_back({{"theta_deg", t}, {"rgb", {rho[0], rho[1], rho[2]}}});
      if (!al->common.json)
        std::printf("theta_i %5.1f deg: albedo %.5f %.5f %.5f\n", t, rho[0], rho[1], rho[2]);
    }
    j["energy_conserving_at_these_angles"] = conserves;
    if (al->common.json)
      print_json(j);
    else
      std::printf("%s: %s, %s at these angles\n", b->name().c_str(), b->reciprocal() ? "reciprocal" : "not reciprocal",
                  conserves ? "energy conserving" : "NOT energy conserving");
  });
}

}  // namespace aptk::cli
