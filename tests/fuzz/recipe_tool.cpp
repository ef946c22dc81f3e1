// Seeds for the corpora:
//   aptk_fuzz_recipe encode FILE.h5 OUT      the recipe of an HDF5 file (h5_recipe.h)
//   aptk_fuzz_recipe decode RECIPE OUT.h5    the HDF5 file a recipe describes (to look at a finding)
//   aptk_fuzz_recipe journal-seed OUT        a batch journaled for the journal harness's patterns
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>

#include "aptk/acquisition/journal.h"
#include "harness.h"
#include "journal_seed.h"

namespace {
void write(const std::string& path, const std::vector<std::uint8_t>& bytes) {
  aptk::fuzz::write_bytes(path, bytes.data(), bytes.size());
}
}  // namespace

int main(int argc, char** argv) {
  const std::string verb = argc > 1 ? argv[1] : "";
  try {
    if (verb == "encode" && argc == 4) {
      write(argv[3], aptk::fuzz::recipe_of(argv[2]));
    } else if (verb == "decode" && argc == 4) {
      std::ifstream in(argv[2], std::ios::binary);
      const std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
      aptk::fuzz::write_h5_recipe(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size(), argv[3]);
    } else if (verb == "journal-seed" && argc == 3) {
      const std::filesystem::path folder = aptk::fuzz::scratch_dir() / "seed-journal";
      std::filesystem::remove_all(folder);
      const aptk::acquisition::Journal journal(folder, false, aptk::fuzz::journal_run());
      const auto patterns = aptk::fuzz::journal_patterns();
      std::vector<aptk::acquisition::Frame> frames;
      for (std::size_t i = 0; i < patterns.size(); ++i)
        frames.push_back({Eigen::VectorXd::LinSpaced(64, 64, 4000) * double(i + 1), i, 0.5});
      journal.append(0, patterns, frames);
      write(argv[2], aptk::fuzz::recipe_of(journal.batch_path(0).string()));
    } else {
      std::fprintf(stderr, "usage: aptk_fuzz_recipe encode FILE.h5 OUT | decode RECIPE OUT.h5 | journal-seed OUT\n");
      return 2;
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "aptk_fuzz_recipe: %s\n", e.what());
    return 1;
  }
  return 0;
}
