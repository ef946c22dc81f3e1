// aptk view without a browser: each content kind against the library calls it stands for,
// and the server's token and host checks over loopback.
#include <gtest/gtest.h>

#include <cstring>
#include <fstream>

#include "aptk/acquisition/acquire_transport.h"
#include "aptk/acquisition/transport_io.h"
#include "aptk/algorithms/factorization.h"
#include "aptk/algorithms/factorization_io.h"
#include "aptk/algorithms/shade_tree_edit.h"
#include "aptk/core/error.h"
#include "aptk/core/image.h"
#include "aptk/core/pictures.h"
#include "aptk/datasets/svbrdf.h"
#include "aptk/datasets/transport_scene.h"
#include "aptk/view/view_server.h"
#include "../test_util.h"

// Last: <resolv.h>, which httplib includes, defines a macro _res that Eigen uses as a name.
#include <httplib.h>

namespace aptk {
namespace {

using acquisition::TransportFile;

std::string scene_file(const test::TempDir& dir) {
  datasets::TransportSceneOptions o;
  o.projector_width = o.projector_height = 12;
  o.camera_width = 16;
  o.camera_height = 10;
  TransportFile t = TransportFile::csr(datasets::make_transport_scene(o));
  t.projector_width = t.projector_height = 12;
  t.camera_width = 16;
  t.camera_height = 10;
  const std::string path = dir.file("scene.h5");
  acquisition::save_transport(path, t, make_provenance("test"));
  return path;
}

std::string float32(const Eigen::VectorXd& v) {
  std::string s(std::size_t(v.size()) * 4, '\0');
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    const float x = float(v(i));
    std::memcpy(s.data() + 4 * i, &x, 4);
  }
  return s;
}

Image decode(const std::string& bytes, const test::TempDir& dir, const std::string& name) {
  const std::string path = dir.file(name);
  std::ofstream(path, std::ios::binary) << bytes;
  return read_image(path);
}

view::Response post(view::Content& c, const std::string& path, std::string body, std::map<std::string, std::string> query = {}) {
  view::Request r;
  r.method = "POST";
  r.path = path;
  r.body = std::move(body);
  r.query = std::move(query);
  return c.handle(r);
}

TEST(ViewTransport, RelightsAsTheLibraryDoesWithPatternsAtSixteenBitLevels) {
  test::TempDir dir;
  const std::string file = scene_file(dir);
  auto content = view::open_content(file);
  ASSERT_EQ(content->kind(), "transport");
  EXPECT_EQ(content->info()["projector"]["width"], 12);
  const TransportFile t = acquisition::read_transport(h5::File::open(file));
  // A pattern off the 16-bit levels: the server rounds it as the saved PNG stores it.
  Eigen::VectorXd p = Eigen::VectorXd::LinSpaced(144, -0.2, 1.3);
  const view::Response png = post(*content, "transport/pattern.png", float32(p));
  int depth = 0;
  const std::string saved = dir.file("pattern.png");
  std::ofstream(saved, std::ios::binary) << png.body;
  const Image pattern = read_png(saved, &depth);
  EXPECT_EQ(depth, 16);
  const Eigen::VectorXd levels = channel_mean(pattern);
  EXPECT_EQ(levels(0), 0.0);    // clamped
  EXPECT_EQ(levels(143), 1.0);
  const view::Response pfm = post(*content, "transport/relight", float32(p), {{"format", "pfm"}, {"exposure", "2"}});
  const Image linear = decode(pfm.body, dir, "relit.pfm");
  const Eigen::VectorXd y = t.relight_view(levels, 0, 0);
  ASSERT_EQ(linear.width, 16);
  for (Eigen::Index i = 0; i < y.size(); ++i) EXPECT_EQ(linear.pixels[std::size_t(3 * i)], float(2 * y(i))) << i;
  // The picture: sRGB PNG of the values times exposure x the floodlit image's display scale.
  const view::Response picture = post(*content, "transport/relight", float32(p));
  const double scale = display_scale(t.relight_view(Eigen::VectorXd::Ones(144), 0, 0));
  const auto stats = nlohmann::json::parse(picture.headers.at("X-Aptk-Stats"));
  EXPECT_DOUBLE_EQ(stats["picture_scale"].get<double>(), scale);
  EXPECT_EQ(picture.body, encode_picture_png(gray_image(y, 16, 10, scale)));
}

TEST(ViewTransport, DualImageIsTheTransposeUnderCameraLight) {
  test::TempDir dir;
  const std::string file = scene_file(dir);
  auto content = view::open_content(file);
  const TransportFile t = acquisition::read_transport(h5::File::open(file));
  Eigen::VectorXd c = Eigen::VectorXd::Zero(160);
  c.segment(40, 30).setConstant(0.75);
  const Image d = decode(post(*content, "transport/dual", float32(c), {{"format", "pfm"}}).body, dir, "d.pfm");
  const Eigen::VectorXd truth = t.dual_view(c, 0, 0);
  for (Eigen::Index i = 0; i < truth.size(); ++i)
    EXPECT_NEAR(d.pixels[std::size_t(3 * i)], truth(i) / truth.maxCoeff(), 1e-6) << i;  // aptk dual normalizes its maximum
}

TEST(ViewTransport, MalformedRequestsAreRefusedByName) {
  test::TempDir dir;
  auto content = view::open_content(scene_file(dir));
  EXPECT_THROW(
      {
        try {
          post(*content, "transport/relight", std::string(10, '\0'));
        } catch (const InputError& e) {
          EXPECT_NE(std::string(e.what()).find("144 float32 values"), std::string::npos) << e.what();
          throw;
        }
      },
      InputError);
  EXPECT_THROW(post(*content, "transport/relight", float32(Eigen::VectorXd::Ones(144)), {{"projector_view", "3"}}), InputError);
  EXPECT_THROW(post(*content, "transport/relight", float32(Eigen::VectorXd::Ones(144)), {{"exposure", "bright"}}), InputError);
  Eigen::VectorXd bad = Eigen::VectorXd::Ones(144);
  bad(7) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(post(*content, "transport/relight", float32(bad)), InputError);
  EXPECT_EQ(post(*content, "transport/nothing", "").status, 404);
}

TEST(ViewContent, AFileOfAnotherKindIsRefusedWithWhatWasExpected) {
  test::TempDir dir;
  datasets::SvbrdfOptions o;
  o.width = 6;
  o.height = 5;
  o.lights = 6;
  o.views = 1;
  datasets::write_svbrdf(datasets::make_svbrdf(o), dir.file("s.h5"));
  try {
    view::open_content(dir.file("s.h5"));
    FAIL() << "an SVBRDF is not something aptk view shows";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("holds no transport"), std::string::npos) << e.what();
  }
}

struct TreeFixture {
  test::TempDir dir;
  std::string file = dir.file("tree.h5");
  ShadeTree tree;
  TreeFixture() {
    datasets::SvbrdfOptions o;
    o.width = 8;
    o.height = 6;
    o.lights = 12;
    o.views = 2;
    o.materials = 2;
    o.overlay = false;
    const std::string svbrdf = dir.file("s.h5");
    datasets::write_svbrdf(datasets::make_svbrdf(o), svbrdf);
    const datasets::SvbrdfMatrix s = datasets::read_svbrdf_matrix(svbrdf);
    TreeShape shape;
    shape.materials = 2;
    shape.terms = 2;
    tree = build_shade_tree(s.values, s.lights, s.views, s.height, s.width, ShadeTreeOptions(shape));
    h5::write_atomically(file, [&](h5::File& f) { write_shade_tree(f, tree); });
  }
};

TEST(ViewShadeTree, SavedEditsAreTheLibrarysEditsAndTheInputIsNeverOverwritten) {
  TreeFixture fx;
  auto content = view::open_content(fx.file);
  ASSERT_EQ(content->kind(), "shade_tree");
  Eigen::VectorXd curve = fx.tree.basis[1][0].theta_h * 1.5;
  curve(3) = 0.25;
  nlohmann::json edits = nlohmann::json::array();
  edits.push_back({{"kind", "curve"}, {"material", 1}, {"term", 0}, {"curve", "h"},
                   {"values", std::vector<double>(curve.data(), curve.data() + curve.size())}});
  edits.push_back({{"kind", "shinier"}, {"material", 0}, {"factor", 1.7}});
  edits.push_back({{"kind", "swap"}, {"material", 0}, {"other", 1}});
  EXPECT_EQ(post(*content, "tree/edits", edits.dump()).status, 200);
  std::vector<ShadeTreeEdit> same(3);
  same[0].kind = ShadeTreeEdit::Kind::Curve;
  same[0].material = 1;
  same[0].values = curve;
  same[1].kind = ShadeTreeEdit::Kind::Shinier;
  same[1].factor = 1.7;
  same[2].kind = ShadeTreeEdit::Kind::Swap;
  same[2].other = 1;
  const ShadeTree expected = apply_edits(fx.tree, same);

  const std::string out = fx.dir.file("edited.h5");
  EXPECT_EQ(post(*content, "tree/save", nlohmann::json{{"path", out}}.dump()).status, 200);
  const ShadeTree saved = read_shade_tree(h5::File::open(out));
  EXPECT_EQ(saved.weights, expected.weights);
  for (std::size_t k = 0; k < 2; ++k)
    for (std::size_t j = 0; j < 2; ++j) EXPECT_EQ(saved.basis[k][j].theta_h, expected.basis[k][j].theta_h) << k << "/" << j;
  EXPECT_EQ(h5::File::open(out).string_attribute("/", "edited_from").value_or(""), fx.file);

  // A bad edit changes nothing; saving over the tree being edited is refused.
  const ShadeTree before = read_shade_tree(h5::File::open(fx.file));
  nlohmann::json bad = edits;
  bad.push_back({{"kind", "shinier"}, {"material", 5}, {"factor", 2.0}});
  EXPECT_THROW(post(*content, "tree/edits", bad.dump()), InputError);
  view::Request get;
  get.method = "GET";
  get.path = "tree/edits";
  EXPECT_EQ(nlohmann::json::parse(content->handle(get).body).size(), 3u);
  EXPECT_THROW(post(*content, "tree/save", nlohmann::json{{"path", fx.file}}.dump()), InputError);
  EXPECT_THROW(post(*content, "tree/save", nlohmann::json{{"path", fx.dir.file("x") + std::string(1, '\0') + ".h5"}}.dump()),
               InputError);  // the OS would write to x
  EXPECT_THROW(post(*content, "tree/save", nlohmann::json{{"path", fx.dir.file("no/such/folder/t.h5")}}.dump()), InputError);
  EXPECT_EQ(read_shade_tree(h5::File::open(fx.file)).weights, before.weights);
}

TEST(ComponentErrors, MatchExplicitResidualsOfEverySubset) {
  std::mt19937 rng(test::test_seed());
  std::normal_distribution<double> n;
  Factorization f;
  f.W = Eigen::MatrixXd::NullaryExpr(40, 3, [&] { return n(rng); });
  f.H = Eigen::MatrixXd::NullaryExpr(3, 25, [&] { return n(rng); });
  f.mean = Eigen::RowVectorXd::NullaryExpr(25, [&] { return n(rng); });
  Eigen::MatrixXd X = f.W * f.H;
  X.rowwise() += f.mean;
  X += 0.1 * Eigen::MatrixXd::NullaryExpr(40, 25, [&] { return n(rng); });
  const ComponentErrors e = component_errors(f, X);
  auto explicit_error = [&](std::vector<int> keep) {
    Eigen::MatrixXd R = X.rowwise() - f.mean;
    for (int k : keep) R -= f.W.col(k) * f.H.row(k);
    return R.norm() / X.norm();
  };
  EXPECT_NEAR(e.first(0), explicit_error({0}), 1e-10);
  EXPECT_NEAR(e.first(1), explicit_error({0, 1}), 1e-10);
  EXPECT_NEAR(e.first(2), explicit_error({0, 1, 2}), 1e-10);
  EXPECT_NEAR(e.first(2), f.relative_error(X), 1e-10);
  EXPECT_NEAR(e.without(1), explicit_error({0, 2}), 1e-10);
  EXPECT_THROW(component_errors(f, X.leftCols(10)), InputError);
}

TEST(ViewServer, StopsAtOnceAfterStarting) {
  test::TempDir dir;
  view::ViewOptions o;
  o.file = scene_file(dir);
  for (int i = 0; i < 20; ++i) {  // a stop right after the start must not leave the thread serving
    view::ViewServer server(o);
    server.start();
    server.stop();
  }
  view::ViewServer never_started(o);  // destroyed without serving
  SUCCEED();
}

TEST(ViewServer, AnswersOnlyWithItsTokenAndToTheLoopbackName) {
  test::TempDir dir;
  view::ViewOptions o;
  o.file = scene_file(dir);
  view::ViewServer server(o);
  server.start();
  ASSERT_GT(server.port(), 0);
  EXPECT_EQ(server.token().size(), 32u);
  httplib::Client client("127.0.0.1", server.port());
  auto page = client.Get("/");
  ASSERT_TRUE(page);
  EXPECT_EQ(page->status, 200);
  EXPECT_NE(page->body.find("aptk view"), std::string::npos);
  auto script = client.Get("/static/transport.js");
  ASSERT_TRUE(script);
  EXPECT_EQ(script->status, 200);
  EXPECT_NE(script->get_header_value("Content-Type").find("javascript"), std::string::npos);
  EXPECT_EQ(client.Get("/static/missing.js")->status, 404);

  auto info = client.Get("/api/info", {{"X-Aptk-Token", server.token()}});
  ASSERT_TRUE(info);
  EXPECT_EQ(info->status, 200);
  EXPECT_EQ(nlohmann::json::parse(info->body)["kind"], "transport");
  EXPECT_EQ(client.Get("/api/info")->status, 403);
  EXPECT_EQ(client.Get("/api/info", {{"X-Aptk-Token", "0123"}})->status, 403);
  // DNS rebinding: a page of another site that resolves to 127.0.0.1 names its own host.
  EXPECT_EQ(client.Get("/api/info", {{"X-Aptk-Token", server.token()}, {"Host", "example.com"}})->status, 403);
  auto bad = client.Post("/api/transport/relight", {{"X-Aptk-Token", server.token()}}, "abc", "application/octet-stream");
  ASSERT_TRUE(bad);
  EXPECT_EQ(bad->status, 400);
  EXPECT_NE(nlohmann::json::parse(bad->body)["error"].get<std::string>().find("float32"), std::string::npos);
  server.stop();
}

}  // namespace
}  // namespace aptk
