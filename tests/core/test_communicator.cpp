#include <gtest/gtest.h>

#include "aptk/core/communicator.h"
#include "aptk/core/error.h"

namespace aptk {
namespace {

TEST(RowBlocks, AreBalancedContiguousAndInRankOrder) {
  for (std::size_t total : {0u, 1u, 2u, 7u, 29u, 100u})
    for (int size : {1, 2, 3, 8}) {
      const std::vector<RowBlock> blocks = row_blocks(total, size);
      ASSERT_EQ(blocks.size(), std::size_t(size));
      std::size_t next = 0, smallest = total, largest = 0;
      for (const RowBlock& b : blocks) {
        EXPECT_EQ(b.first, next) << total << " rows over " << size;
        next += b.count;
        smallest = std::min(smallest, b.count);
        largest = std::max(largest, b.count);
      }
      EXPECT_EQ(next, total);
      EXPECT_LE(largest - std::min(smallest, largest), 1u) << total << " rows over " << size;
      // The larger blocks come first.
      for (std::size_t r = 1; r < blocks.size(); ++r) EXPECT_GE(blocks[r - 1].count, blocks[r].count);
    }
}

TEST(SerialCommunicator, CollectivesAreTheIdentity) {
  const Communicator& c = serial_communicator();
  EXPECT_EQ(c.size(), 1);
  EXPECT_TRUE(c.is_root());
  EXPECT_EQ(c.sum(2.5), 2.5);
  EXPECT_EQ(c.max(-1.0), -1.0);
  EXPECT_TRUE(c.agree(true));
  EXPECT_EQ(agree_on_stop(c, false, true, true), StopDecision::Converged);
  EXPECT_EQ(agree_on_stop(c, true, true, true), StopDecision::Cancelled);
  const Eigen::MatrixXd M = Eigen::MatrixXd::Random(4, 3);
  EXPECT_EQ(gather_rows(c, M), M);
  EXPECT_EQ(gather_all_rows(c, M), M);
  const RowLayout layout = row_layout(c, 4);
  EXPECT_EQ(layout.first, 0u);
  EXPECT_EQ(layout.total, 4u);
  EXPECT_EQ(c.bytes_sent(), 0u);
}

TEST(SerialCommunicator, CheckRethrowsTheErrorItself) {
  const Communicator& c = serial_communicator();
  EXPECT_NO_THROW(c.check(nullptr));
  try {
    collectively(c, [] { throw IoError("disk full"); });
    FAIL() << "no error";
  } catch (const IoError& e) {
    EXPECT_STREQ(e.what(), "disk full");  // one process: no rank prefix
  }
}

}  // namespace
}  // namespace aptk
