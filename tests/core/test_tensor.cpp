#include <gtest/gtest.h>

#include "aptk/core/error.h"
#include "aptk/core/tensor.h"

namespace aptk {
namespace {

Tensor<double> iota_tensor(Shape shape) {
  Tensor<double> t(shape);
  for (std::size_t i = 0; i < t.size(); ++i) t[i] = double(i);
  return t;
}

TEST(Tensor, RowMajorOffsetsAndStrides) {
  Tensor<double> t = iota_tensor({2, 3, 4});
  EXPECT_EQ(t.strides(), (Shape{12, 4, 1}));
  EXPECT_EQ(t.at({1, 2, 3}), 23.0);
  EXPECT_EQ(t.at({0, 1, 0}), 4.0);
  EXPECT_EQ(unravel_index(23, t.shape()), (Shape{1, 2, 3}));
  EXPECT_THROW(t.at({2, 0, 0}), std::logic_error);
}

TEST(Tensor, MatrixViewSharesMemory) {
  Tensor<float> t({4, 5, 6});
  auto m = t.matrix(2);
  EXPECT_EQ(m.rows(), 20);
  EXPECT_EQ(m.cols(), 6);
  EXPECT_EQ(m.data(), t.data());
  m(7, 3) = 42.0f;  // row 7 = (1, 2)
  EXPECT_EQ(t.at({1, 2, 3}), 42.0f);
}

TEST(Tensor, UnfoldMatchesDefinitionAndFoldInverts) {
  const Shape shape{3, 4, 2, 5};
  const Tensor<double> t = iota_tensor(shape);
  for (std::size_t mode = 0; mode < shape.size(); ++mode) {
    const auto M = t.unfold(mode);
    ASSERT_EQ(M.rows(), Eigen::Index(shape[mode]));
    ASSERT_EQ(M.cols(), Eigen::Index(t.size() / shape[mode]));
    // Column index = row-major linear index over the remaining modes.
    for (std::size_t lin = 0; lin < t.size(); ++lin) {
      const Shape idx = unravel_index(lin, shape);
      std::size_t col = 0;
      for (std::size_t k = 0; k < shape.size(); ++k)
        if (k != mode) col = col * shape[k] + idx[k];
      ASSERT_EQ(M(Eigen::Index(idx[mode]), Eigen::Index(col)), t[lin]) << "mode " << mode;
    }
    const Tensor<double> back = Tensor<double>::fold(M, mode, shape);
    EXPECT_EQ(std::vector<double>(back.values().begin(), back.values().end()),
              std::vector<double>(t.values().begin(), t.values().end()));
  }
}

TEST(Tensor, Mode0UnfoldingIsTheMatrixView) {
  const Tensor<double> t = iota_tensor({3, 4, 5});
  EXPECT_EQ((t.unfold(0) - Eigen::MatrixXd(t.matrix(1))).norm(), 0.0);
}

TEST(Tensor, AxisNames) {
  Tensor<double> t({2, 3}, {"y", "x"});
  EXPECT_EQ(t.axis("x"), 1u);
  EXPECT_TRUE(t.has_axis("y"));
  try {
    t.axis("light");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("'light' does not exist"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("y,x"), std::string::npos) << e.what();
  }
  EXPECT_THROW(Tensor<double>({2, 3}, std::vector<std::string>{"y"}), InputError);
  EXPECT_THROW(Tensor<double>({2, 3}, std::vector<double>(5), {}), InputError);
}

TEST(Tensor, ReshapeAndFoldErrors) {
  Tensor<double> t = iota_tensor({2, 6});
  EXPECT_EQ(t.reshaped({3, 4}).shape(), (Shape{3, 4}));
  EXPECT_THROW(t.reshaped({5}), InputError);
  EXPECT_THROW(Tensor<double>::fold(Eigen::MatrixXd::Zero(3, 3), 0, {2, 6}), InputError);
}

TEST(Tensor, NonFinite) {
  Tensor<double> t({3});
  EXPECT_EQ(t.first_non_finite(), -1);
  t[2] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(t.first_non_finite(), 2);
}

}  // namespace
}  // namespace aptk
