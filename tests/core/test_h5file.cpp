#include <gtest/gtest.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <fcntl.h>
#include <sys/resource.h>
#include <unistd.h>

#include <csignal>
#include <filesystem>
#include <fstream>

#include "../test_util.h"
#include "aptk/core/atomic_file.h"
#include "aptk/core/error.h"
#include "aptk/core/h5file.h"
#include "aptk/core/rng.h"

namespace aptk {
namespace {

using test::TempDir;

template <typename T>
Tensor<T> ramp(Shape shape) {
  Tensor<T> t(std::move(shape));
  for (std::size_t i = 0; i < t.size(); ++i) t[i] = T(i % 251);
  return t;
}

template <typename T>
void expect_equal(const Tensor<T>& a, const Tensor<T>& b) {
  ASSERT_EQ(a.shape(), b.shape());
  for (std::size_t i = 0; i < a.size(); ++i) ASSERT_EQ(a[i], b[i]) << "at " << i;
}

TEST(H5File, RoundTripEveryType) {
  TempDir dir;
  const std::string path = dir.file("types.h5");
  {
    h5::File f = h5::File::create(path);
    f.write("/f32", ramp<float>({3, 4, 5}));
    f.write("/f64", ramp<double>({7}));
    f.write("/i64", ramp<std::int64_t>({2, 2}));
    f.write("/u8", ramp<std::uint8_t>({4, 4}));
    f.write("/group/u16", ramp<std::uint16_t>({5, 3}));
  }
  const h5::File f = h5::File::open(path);
  expect_equal(f.read<float>("/f32"), ramp<float>({3, 4, 5}));
  expect_equal(f.read<double>("/f64"), ramp<double>({7}));
  expect_equal(f.read<std::int64_t>("/i64"), ramp<std::int64_t>({2, 2}));
  expect_equal(f.read<std::uint8_t>("/u8"), ramp<std::uint8_t>({4, 4}));
  expect_equal(f.read<std::uint16_t>("group/u16"), ramp<std::uint16_t>({5, 3}));
  EXPECT_EQ(f.info("/f32").type, "float32");
  EXPECT_EQ(f.info("/u8").type, "uint8");
  // Any numeric dataset converts on read.
  const Tensor<double> widened = f.read<double>("/u8");
  EXPECT_EQ(widened.at({1, 1}), 5.0);
}

TEST(H5File, OnDiskTypeConversionAndAxes) {
  TempDir dir;
  const std::string path = dir.file("axes.h5");
  Tensor<double> t = ramp<double>({4, 3});
  t.set_axes({"texel", "channel"});
  {
    h5::File f = h5::File::create(path);
    h5::WriteOptions o;
    o.dtype = h5::DType::Float32;
    f.write("/t", t, o);
  }
  const h5::File f = h5::File::open(path);
  EXPECT_EQ(f.info("/t").type, "float32");
  const Tensor<double> back = f.read<double>("/t");
  EXPECT_EQ(back.axes(), (std::vector<std::string>{"texel", "channel"}));
  expect_equal(back, t);
}

TEST(H5File, LargeDatasetsAreChunkedAndCompressed) {
  TempDir dir;
  const std::string path = dir.file("big.h5");
  Tensor<float> big = ramp<float>({600, 1000});  // 2.4 MB
  {
    h5::File f = h5::File::create(path);
    f.write("/big", big);
  }
  const h5::File f = h5::File::open(path);
  const h5::ObjectInfo info = f.info("/big");
  EXPECT_TRUE(info.chunked);
  EXPECT_NE(info.filters.find("deflate"), std::string::npos) << info.filters;
  EXPECT_LT(std::filesystem::file_size(path), std::size_t(2400000));
  expect_equal(f.read<float>("/big"), big);
}

// Large writes deflate their chunks on every thread and store them directly: HDF5's own
// filters must read them back, the padded last chunk included, and the hyperslab reads too.
TEST(H5File, ChunksCompressedInParallelReadBackThroughHdf5sFilters) {
  TempDir dir;
  const std::string path = dir.file("chunks.h5");
  Tensor<double> cube({70, 33, 61});  // 1.1 MB: chunks of 65 rows, the last one 5 rows
  Rng rng(3);
  for (std::size_t i = 0; i < cube.size(); ++i) cube[i] = i % 3 == 0 ? 0.0 : rng.normal();
  Tensor<std::int64_t> ids({300000});  // 2.4 MB of integers
  for (std::size_t i = 0; i < ids.size(); ++i) ids[i] = std::int64_t(i * i % 1000003) - 500000;
  Tensor<std::uint8_t> noise({3000, 1000});  // random bytes: deflate cannot shrink them, and is skipped
  for (std::size_t i = 0; i < noise.size(); ++i) noise[i] = std::uint8_t(rng.uniform() * 256);
  {
    h5::File f = h5::File::create(path);
    f.write("/cube", cube);
    f.write("/ids", ids);
    f.write("/noise", noise);
  }
  expect_equal(h5::File::open(path).read<std::uint8_t>("/noise"), noise);
  const h5::File f = h5::File::open(path);
  for (const char* d : {"/cube", "/ids"}) {
    EXPECT_EQ(f.info(d).filters, "shuffle,deflate(1)") << d;
    EXPECT_TRUE(f.info(d).chunked) << d;
  }
  expect_equal(f.read<double>("/cube"), cube);
  expect_equal(f.read<std::int64_t>("/ids"), ids);
  const Tensor<double> tail = f.read_rows<double>("/cube", 64, 6);  // across the last boundary
  for (std::size_t i = 0; i < tail.size(); ++i) ASSERT_EQ(tail[i], cube[64 * 33 * 61 + i]);
  // The numbers shrink; the random bytes are stored as they are (their last chunk padded).
  EXPECT_LT(std::filesystem::file_size(path), std::size_t(0.9 * double(cube.size() * 8 + ids.size() * 8) + 1.05 * double(noise.size())));
}

TEST(H5File, RowBlocksReadAndWriteHyperslabs) {
  TempDir dir;
  const std::string path = dir.file("rows.h5");
  const Tensor<double> all = ramp<double>({50, 3, 4});
  {
    h5::File f = h5::File::create(path);
    f.create_dataset("/d", all.shape(), h5::DType::Float64);
    for (std::size_t r = 0; r < 50; r += 7) {
      const std::size_t n = std::min<std::size_t>(7, 50 - r);
      Tensor<double> block({n, 3, 4});
      std::copy(all.data() + r * 12, all.data() + (r + n) * 12, block.data());
      f.write_rows("/d", r, block);
    }
  }
  const h5::File f = h5::File::open(path);
  expect_equal(f.read<double>("/d"), all);
  const Tensor<double> block = f.read_rows<double>("/d", 13, 9);
  ASSERT_EQ(block.shape(), (Shape{9, 3, 4}));
  for (std::size_t i = 0; i < block.size(); ++i) ASSERT_EQ(block[i], all[13 * 12 + i]);
  EXPECT_THROW(f.read_rows<double>("/d", 45, 6), InputError);
}

TEST(H5File, SlabsAlongAnyAxisAreHyperslabs) {
  TempDir dir;
  const std::string path = dir.file("slab.h5");
  const Tensor<double> all = ramp<double>({5, 6, 7});
  h5::File::create(path).write("/d", all);
  const h5::File f = h5::File::open(path);
  for (std::size_t axis = 0; axis < 3; ++axis) {
    const std::size_t first = 1, count = axis + 2;
    const Tensor<double> slab = f.read_slab<double>("/d", axis, first, count);
    Shape expected = all.shape();
    expected[axis] = count;
    ASSERT_EQ(slab.shape(), expected) << "axis " << axis;
    for (std::size_t i = 0; i < slab.size(); ++i) {
      Shape idx = unravel_index(i, slab.shape());
      idx[axis] += first;
      ASSERT_EQ(slab[i], all[(idx[0] * 6 + idx[1]) * 7 + idx[2]]) << "axis " << axis << ", entry " << i;
    }
  }
  EXPECT_EQ(f.read_slab<double>("/d", 2, 3, 0).size(), 0u);
  EXPECT_THROW(f.read_slab<double>("/d", 3, 0, 1), InputError);
  EXPECT_THROW(f.read_slab<double>("/d", 1, 4, 3), InputError);
}

TEST(H5File, ExtendibleDatasetsGrow) {
  TempDir dir;
  const std::string path = dir.file("grow.h5");
  h5::File f = h5::File::create(path);
  f.create_dataset("/log", {0, 2}, h5::DType::Float64, {}, true);
  for (std::size_t i = 0; i < 5; ++i) {
    f.resize_rows("/log", i + 1);
    Tensor<double> row({1, 2}, std::vector<double>{double(i), double(i * i)}, {});
    f.write_rows("/log", i, row);
    f.flush();
  }
  const Tensor<double> log = f.read<double>("/log");
  ASSERT_EQ(log.shape(), (Shape{5, 2}));
  EXPECT_EQ(log.at({4, 1}), 16.0);
}

TEST(H5File, AttributesAndStrings) {
  TempDir dir;
  const std::string path = dir.file("attrs.h5");
  {
    h5::File f = h5::File::create(path);
    f.write("/d", ramp<double>({2}));
    f.set_attribute("/", "name", "aptk test");
    f.set_attribute("/d", "scale", 2.5);
    f.set_attribute("/d", "count", std::int64_t(7));
    f.set_attribute("/d", "list", std::vector<double>{1, 2, 3});
    f.write_strings("/names", {"blue paper", "tape overlay"});
  }
  const h5::File f = h5::File::open(path);
  EXPECT_EQ(f.string_attribute("/", "name").value(), "aptk test");
  EXPECT_EQ(f.number_attribute("/d", "scale").value(), 2.5);
  EXPECT_EQ(f.number_attribute("/d", "count").value(), 7.0);
  EXPECT_EQ(f.numbers_attribute("/d", "list").value(), (std::vector<double>{1, 2, 3}));
  EXPECT_FALSE(f.string_attribute("/d", "missing").has_value());
  EXPECT_EQ(f.read_strings("/names"), (std::vector<std::string>{"blue paper", "tape overlay"}));
  const auto objects = f.list();
  ASSERT_EQ(objects.size(), 2u);
  EXPECT_EQ(objects[0].path, "/d");
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no InputError)";
}

TEST(H5File, BadFilesGiveClearErrors) {
  TempDir dir;
  EXPECT_NE(error_of([&] { h5::File::open(dir.file("missing.h5")); }).find("does not exist"), std::string::npos);

  const std::string empty = dir.file("empty.h5");
  std::ofstream(empty).close();
  EXPECT_NE(error_of([&] { h5::File::open(empty); }).find("is empty"), std::string::npos);

  const std::string text = dir.file("text.h5");
  std::ofstream(text) << "this is not hdf5";
  EXPECT_NE(error_of([&] { h5::File::open(text); }).find("not an HDF5 file"), std::string::npos);

  const std::string good = dir.file("good.h5");
  {
    h5::File f = h5::File::create(good);
    f.write("/x", ramp<double>({400, 400}));
  }
  const std::string cut = dir.file("cut.h5");
  std::filesystem::copy_file(good, cut);
  std::filesystem::resize_file(cut, std::filesystem::file_size(good) / 2);
  const std::string msg = error_of([&] {
    const h5::File f = h5::File::open(cut);
    f.read<double>("/x");
  });
  EXPECT_NE(msg.find("file '" + cut + "' is cut off: it has "), std::string::npos) << msg;
  EXPECT_EQ(msg.find("eof"), std::string::npos) << msg;  // HDF5's internals stay out of it

  // A PNG given as HDF5 is called what it is.
  const std::string png = dir.file("picture.h5");
  std::ofstream(png, std::ios::binary) << "\x89PNG\r\n\x1a\n and the rest";
  EXPECT_NE(error_of([&] { h5::File::open(png); }).find("is not an HDF5 file (it is a PNG image)"), std::string::npos);

  const std::string wrong = error_of([&] { h5::File::open(good).read<double>("/nope"); });
  EXPECT_NE(wrong.find("no dataset '/nope'"), std::string::npos) << wrong;
  EXPECT_NE(wrong.find("/x"), std::string::npos) << wrong;  // lists what is there
}

TEST(H5File, ALockedFileIsExplainedAndNotWaitedFor) {
  TempDir dir;
  const std::string path = dir.file("locked.h5");
  h5::File::create(path).write("/x", ramp<double>({4, 4}));
  // Another program writing the file holds HDF5's exclusive lock (flock).
  const int fd = ::open(path.c_str(), O_RDWR);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(::flock(fd, LOCK_EX | LOCK_NB), 0);
  try {
    h5::File::open(path);
    ADD_FAILURE() << "a locked file opened";
  } catch (const IoError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("is locked by another program"), std::string::npos) << msg;
    EXPECT_NE(msg.find("HDF5_USE_FILE_LOCKING=FALSE"), std::string::npos) << msg;
    EXPECT_EQ(msg.find("errno"), std::string::npos) << msg;
  }
  ::close(fd);
  EXPECT_EQ(h5::File::open(path).read<double>("/x").size(), 16u);
}

TEST(H5File, AnUnreadableFileSaysPermissionDenied) {
  TempDir dir;
  const std::string path = dir.file("private.h5");
  h5::File::create(path).write("/x", ramp<double>({4, 4}));
  std::filesystem::permissions(path, std::filesystem::perms::none);
  // root reads every file: check as an unprivileged user in a child process.
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    if (::geteuid() == 0 && (::setgid(65534) != 0 || ::setuid(65534) != 0)) ::_exit(3);
    try {
      h5::File::open(path);
    } catch (const IoError& e) {
      ::_exit(std::string(e.what()).find("' cannot be read: permission denied") != std::string::npos ? 0 : 1);
    } catch (...) {
    }
    ::_exit(2);
  }
  int status = 0;
  ::waitpid(child, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << "1: another message, 2: no IoError, 3: cannot drop privileges";
}

TEST(H5File, AHostileShapeIsRefusedBeforeAnythingIsAllocated) {
  TempDir dir;
  const std::string path = dir.file("hostile.h5");
  {
    h5::File f = h5::File::create(path);
    f.create_dataset("/huge", {1000000, 1000000}, h5::DType::Float64);  // 8 TB claimed, nothing written
    f.create_dataset("/cube", {1u << 20, 1u << 20, 1u << 20}, h5::DType::Float32);
  }
  const h5::File f = h5::File::open(path);
  const std::string msg = error_of([&] { f.read<double>("/huge"); });
  EXPECT_NE(msg.find("dataset '/huge': claims 1000000000000 elements"), std::string::npos) << msg;
  EXPECT_NE(msg.find("the file is cut off or corrupt"), std::string::npos) << msg;
  EXPECT_NE(error_of([&] { f.read_rows<double>("/huge", 0, 10); }).find("claims 10000000 elements"), std::string::npos);
  EXPECT_NE(error_of([&] { f.read<float>("/cube"); }).find("claims"), std::string::npos);
}

TEST(H5File, ADatasetWhoseChunksWereNeverWrittenIsRefused) {
  TempDir dir;
  const std::string path = dir.file("unwritten.h5");
  {
    h5::File f = h5::File::create(path);
    h5::WriteOptions raw;
    raw.compress_above_bytes = SIZE_MAX;
    f.write("/pad", Tensor<double>({512, 512}), raw);  // 2 MiB stored: the file could hold 2 GiB deflated
    h5::WriteOptions deflated;
    deflated.compress_above_bytes = 0;
    f.create_dataset("/empty", {2000, 2000}, h5::DType::Float64, deflated);  // 32 MB claimed, no chunk written
  }
  const h5::File f = h5::File::open(path);
  const std::string msg = error_of([&] { f.read<double>("/empty"); });
  EXPECT_NE(msg.find("dataset '/empty': claims 4000000 elements"), std::string::npos) << msg;
  EXPECT_NE(msg.find("stores only 0 bytes"), std::string::npos) << msg;
  EXPECT_EQ(f.read<double>("/pad").size(), 512u * 512u);
}

TEST(H5File, IntegerAttributesAreCheckedBeforeTheyAreCast) {
  TempDir dir;
  const std::string path = dir.file("attrs.h5");
  {
    h5::File f = h5::File::create(path);
    f.set_attribute("/", "views", 1e300);
    f.set_attribute("/", "half", 2.5);
    f.set_attribute("/", "seven", std::int64_t(7));
    f.set_attribute("/", "size", std::vector<double>{64, 2.5});
  }
  const h5::File f = h5::File::open(path);
  const std::string msg = error_of([&] { f.integer_attribute("/", "views", 1, 64); });
  EXPECT_NE(msg.find("attribute 'views' is 1e+300, expected an integer in 1..64"), std::string::npos) << msg;
  EXPECT_NE(error_of([&] { f.integer_attribute("/", "half", 0, 10); }).find("'half' is 2.5"), std::string::npos);
  EXPECT_EQ(f.integer_attribute("/", "seven", 0, 10), 7);
  EXPECT_FALSE(f.integer_attribute("/", "absent", 0, 10).has_value());
  EXPECT_NE(error_of([&] { f.integers_attribute("/", "size", 1, 4096); }).find("has 2.5 at index 1"), std::string::npos);
}

TEST(H5File, AFullDiskIsNamedInPlainWordsAndLeavesNoFile) {
  TempDir dir;
  const std::string path = dir.file("big.h5");
  // A file size limit stands in for a full disk: writes past it fail as they would there.
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    ::signal(SIGXFSZ, SIG_IGN);
    const rlimit limit{64 * 1024, 64 * 1024};
    ::setrlimit(RLIMIT_FSIZE, &limit);
    try {
      h5::write_atomically(path, [](h5::File& f) { f.write("/x", ramp<double>({200, 200})); });
    } catch (const IoError& e) {
      const std::string msg = e.what();
      const bool plain = msg.find("file '" + path + "', dataset '/x'") != std::string::npos &&
                         msg.find("File too large") != std::string::npos && msg.find("errno") == std::string::npos &&
                         msg.find('\n') == std::string::npos;
      ::_exit(plain ? 0 : 1);
    } catch (...) {
    }
    ::_exit(2);
  }
  int status = 0;
  ::waitpid(child, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << "1: another message, 2: no IoError";
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));  // neither the file nor a temporary
}

TEST(H5File, SpecParsing) {
  EXPECT_EQ(h5::parse_dataset_spec("a.h5:/x/y"), (std::pair<std::string, std::string>{"a.h5", "/x/y"}));
  EXPECT_EQ(h5::parse_dataset_spec("dir/a.h5", "/svbrdf"),
            (std::pair<std::string, std::string>{"dir/a.h5", "/svbrdf"}));
}

TEST(AtomicOutput, CommitsOrLeavesNothing) {
  TempDir dir;
  const std::string path = dir.file("out.h5");
  {
    AtomicOutput out(path);
    std::ofstream(out.temporary()) << "partial";
  }  // not committed: destination absent, temporary removed
  EXPECT_FALSE(std::filesystem::exists(path));
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
  {
    AtomicOutput out(path);
    std::ofstream(out.temporary()) << "done";
    out.commit();
  }
  EXPECT_TRUE(std::filesystem::exists(path));
  EXPECT_THROW(AtomicOutput(dir.file("no/such/folder/out.h5")), InputError);
  EXPECT_THROW(check_writable_output(dir.path()), InputError);
}

}  // namespace
}  // namespace aptk
