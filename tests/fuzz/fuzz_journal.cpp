// Capture journals as --resume reads them: run.txt and batch-NNNNNN.h5 (frames, exposures,
// the pattern hash and the first sequence number); replayed frames must be usable.
#include <cstring>

#include "aptk/acquisition/journal.h"
#include "harness.h"
#include "journal_seed.h"

using namespace aptk;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::filesystem::path folder = fuzz::scratch_dir() / "journal";
  std::filesystem::create_directories(folder);
  fuzz::write_h5_recipe(data, size, (folder / "batch-000000.h5").string());
  fuzz::write_bytes((folder / "run.txt").string(), reinterpret_cast<const std::uint8_t*>(fuzz::journal_run()),
                    std::strlen(fuzz::journal_run()));
  fuzz::expect_success_or_aptk_error([&] {
    const acquisition::Journal journal(folder, /*resume=*/true, fuzz::journal_run());
    const auto patterns = fuzz::journal_patterns();
    const auto frames = journal.replay(0, patterns);
    if (!frames) return;
    double sum = 0;
    for (const acquisition::Frame& f : *frames) sum += f.dn.sum() * f.exposure;
    (void)sum;
  });
  return 0;
}
