// Dataset specs, axes-aware unfolding and the recorded source of a data matrix.
#include <gtest/gtest.h>

#include "../test_util.h"
#include "aptk/core/data_matrix.h"
#include "aptk/core/error.h"
#include "aptk/core/h5file.h"

namespace aptk {
namespace {

using Spec = std::pair<std::string, std::string>;

TEST(DatasetSpec, TakesBothFormsH5pyNames) {
  EXPECT_EQ(h5::parse_dataset_spec("a.h5:/x/y"), (Spec{"a.h5", "/x/y"}));
  EXPECT_EQ(h5::parse_dataset_spec("a.h5:x/y"), (Spec{"a.h5", "/x/y"}));
  EXPECT_EQ(h5::parse_dataset_spec("dir/b.HDF5:data"), (Spec{"dir/b.HDF5", "/data"}));
  EXPECT_EQ(h5::parse_dataset_spec("a.h5"), (Spec{"a.h5", ""}));
  EXPECT_EQ(h5::parse_dataset_spec("a.h5", "/svbrdf"), (Spec{"a.h5", "/svbrdf"}));
  // A colon that names no dataset stays part of the path.
  EXPECT_EQ(h5::parse_dataset_spec("run:3/a.h5"), (Spec{"run:3/a.h5", ""}));
  EXPECT_EQ(h5::parse_dataset_spec("run:3/a.h5:/T"), (Spec{"run:3/a.h5", "/T"}));
}

class DataMatrixTest : public ::testing::Test {
 protected:
  void SetUp() override {
    h5::File f = h5::File::create(dir_.file("d.h5"));
    Tensor<double> image({4, 3, 2, 5}, {"y", "x", "light", "channel"});
    for (std::size_t i = 0; i < image.size(); ++i) image[i] = double(i);
    f.write("/images/svbrdf", image);
    Tensor<double> unnamed({4, 3, 2});
    for (std::size_t i = 0; i < unnamed.size(); ++i) unnamed[i] = double(i);
    f.write("/unnamed", unnamed);
    f.write_matrix("/M", test::gaussian(6, 2, 1));
  }
  std::string file() const { return dir_.file("d.h5"); }
  test::TempDir dir_;
};

TEST_F(DataMatrixTest, UnfoldsByTheAxesAttribute) {
  const DataMatrix d = load_data_matrix(file() + ":images/svbrdf");
  EXPECT_EQ(d.dataset, "/images/svbrdf");
  EXPECT_EQ(d.row_axes, 2u);  // y,x: the texels of an image grid
  ASSERT_TRUE(d.grid.has_value());
  EXPECT_EQ(*d.grid, std::make_pair(4, 3));
  EXPECT_EQ(d.X.rows(), 12);
  EXPECT_EQ(d.X.cols(), 10);
  // Row-major unfolding, as numpy's reshape: X(r, c) = value at linear index r * 10 + c.
  EXPECT_EQ(d.X(5, 7), 57.0);
  EXPECT_EQ(d.rows.total, 12u);
}

TEST_F(DataMatrixTest, RefusesToGuessTheRowsOfAnUnnamedTensor) {
  try {
    load_data_matrix(file() + ":/unnamed");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("no 'axes' attribute"), std::string::npos) << m;
    EXPECT_NE(m.find("DataMatrixOptions::row_axes"), std::string::npos) << m;
  }
  const DataMatrix d = load_data_matrix(file() + ":/unnamed", {2});
  EXPECT_EQ(d.X.rows(), 12);
  EXPECT_EQ(d.X.cols(), 2);
  EXPECT_FALSE(d.grid.has_value());
  EXPECT_THROW(load_data_matrix(file() + ":/unnamed", {3}), InputError);  // no columns left
  // A matrix needs no axes: its rows are its rows.
  EXPECT_EQ(load_data_matrix(file() + ":/M").X.rows(), 6);
}

TEST_F(DataMatrixTest, TheSourceIsRecordedAndReadBack) {
  const DataMatrix d = load_data_matrix(file() + ":/images/svbrdf");
  {
    h5::File out = h5::File::create(dir_.file("r.h5"));
    d.write_attributes(out);
  }
  const DataSource s = DataSource::read_attributes(h5::File::open(dir_.file("r.h5")));
  EXPECT_EQ(s.spec(), d.spec());
  EXPECT_EQ(s.shape, (Shape{4, 3, 2, 5}));
  EXPECT_EQ(s.axes, (std::vector<std::string>{"y", "x", "light", "channel"}));
  EXPECT_EQ(s.row_axes, 2u);
  EXPECT_EQ(s.grid, d.grid);
  EXPECT_EQ(s.rows.total, 12u);
}

TEST_F(DataMatrixTest, NamesTheDefaultDatasetOrAsksForOne) {
  EXPECT_THROW(default_dataset(h5::File::open(file())), InputError);  // three datasets, none standard
  {
    h5::File f = h5::File::create(dir_.file("one.h5"));
    f.write_matrix("/only", test::gaussian(2, 2, 3));
  }
  EXPECT_EQ(default_dataset(h5::File::open(dir_.file("one.h5"))), "/only");
  Tensor<double> bad({2, 2});
  bad[3] = std::numeric_limits<double>::infinity();
  {
    h5::File f = h5::File::create(dir_.file("inf.h5"));
    f.write("/X", bad);
  }
  try {
    load_data_matrix(dir_.file("inf.h5"));
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("entry (1, 1) is inf"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace aptk
