// A factorization in aptk view: weight maps (W's columns on the texel grid) and components
// (H's rows), with what each component explains of the data when the input can be read.
#include <filesystem>

#include "aptk/algorithms/factorization_io.h"
#include "aptk/core/data_matrix.h"
#include "aptk/core/error.h"
#include "aptk/core/image.h"
#include "aptk/core/pictures.h"
#include "aptk/core/plot.h"
#include "contents.h"

namespace aptk::view {

using detail::concat;
using nlohmann::json;

namespace {

/// Inputs larger than this (as double) are not read for the component errors.
constexpr double kMaxErrorInputBytes = 2.0 * 1024 * 1024 * 1024;

std::vector<double> as_vector(const Eigen::VectorXd& v) { return {v.data(), v.data() + v.size()}; }

/// Values against their index.
Image index_plot(const Eigen::VectorXd& y, const std::string& label, PlotOptions options) {
  PlotSeries s;
  s.label = label;
  for (Eigen::Index i = 0; i < y.size(); ++i) {
    s.x.push_back(double(i));
    s.y.push_back(y(i));
  }
  return plot({s}, options);
}

class FactorizationContent final : public Content {
 public:
  FactorizationContent(const h5::File& file) : f_(read_factorization(file, "/")) {
    method_ = file.string_attribute("/", "method").value_or("factorization");
    if (auto e = file.number_attribute("/", "relative_error")) relative_error_ = *e;
    signed_ = f_.W.size() > 0 && f_.W.minCoeff() < 0;
    try {
      source_ = DataSource::read_attributes(file, "/");
      if (source_->grid && Eigen::Index(source_->grid->first) * source_->grid->second != f_.W.rows()) source_->grid.reset();
    } catch (const InputError&) {
      source_.reset();
    }
    compute_errors();
  }

  std::string kind() const override { return "factorization"; }

  json info() const override {
    json j{{"method", method_}, {"rank", f_.W.cols()}, {"rows", f_.W.rows()}, {"columns", f_.H.cols()},
           {"signed", signed_}, {"clusters", !f_.labels.empty()}};
    if (relative_error_) j["relative_error"] = *relative_error_;
    if (source_ && source_->grid) j["grid"] = {source_->grid->first, source_->grid->second};
    if (source_) j["input"] = source_->spec();
    if (f_.singular_values.size()) j["singular_values"] = as_vector(f_.singular_values);
    if (f_.explained_variance_ratio.size()) j["explained_variance_ratio"] = as_vector(f_.explained_variance_ratio);
    if (errors_) {
      j["errors"] = {{"first", as_vector(errors_->first)}, {"without", as_vector(errors_->without)}};
    } else {
      j["errors_unavailable"] = errors_unavailable_;
    }
    return j;
  }

  Response handle(const Request& r) override {
    if (r.method != "GET") return not_found(r);
    if (r.path == "factorization/weights.png") return Response::png(encode_png(weight_picture(component(r))));
    if (r.path == "factorization/component.png") return Response::png(encode_png(component_plot(component(r))));
    if (r.path == "factorization/labels.png") {
      if (f_.labels.empty() || !source_ || !source_->grid) throw InputError("labels: the result has no labels on a grid");
      return Response::png(encode_png(label_map(f_.labels, int(f_.H.rows()), source_->grid->first, source_->grid->second)));
    }
    return not_found(r);
  }

 private:
  int component(const Request& r) const {
    const int k = r.integer("component", 0);
    if (k < 0 || k >= f_.W.cols()) throw InputError(concat("component ", k, ": the result has components 0..", f_.W.cols() - 1));
    return k;
  }

  /// W's column k on the grid, enlarged (signed factors green/red, others gray to their
  /// maximum), or plotted against the row when the rows are not a grid.
  Image weight_picture(int k) const {
    if (!source_ || !source_->grid) {
      PlotOptions po;
      po.title = concat("weights of component ", k);
      po.x_label = "row";
      return index_plot(f_.W.col(k), concat("W column ", k), po);
    }
    const auto [h, w] = *source_->grid;
    Eigen::MatrixXd map(h, w);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) map(y, x) = f_.W(Eigen::Index(y) * w + x, k);
    const Image img = signed_ ? colorize_signed(map) : colorize_gray(map, 0.0, map.maxCoeff());
    return upscale(img, std::max(1, 320 / std::max(h, w)));
  }

  Image component_plot(int k) const {
    PlotOptions po;
    po.title = concat("component ", k, " (row ", k, " of H)");
    po.x_label = "column of the data";
    po.width = 560;
    po.height = 320;
    return index_plot(f_.H.row(k).transpose(), concat("H row ", k), po);
  }

  void compute_errors() {
    if (!source_) {
      errors_unavailable_ = "the result does not name its input";
      return;
    }
    if (!std::filesystem::exists(source_->file)) {
      errors_unavailable_ = concat("its input '", source_->file, "' is not at hand");
      return;
    }
    if (double(f_.W.rows()) * double(f_.H.cols()) * 8 > kMaxErrorInputBytes) {
      errors_unavailable_ = "its input is larger than 2 GiB as double";
      return;
    }
    try {
      DataMatrixOptions o;
      o.row_axes = source_->row_axes;
      const DataMatrix X = load_data_matrix(source_->spec(), o);
      errors_ = component_errors(f_, X.X);
    } catch (const Error& e) {  // a bad or unreadable input leaves the page without the table, not down
      errors_unavailable_ = concat("its input cannot be read: ", e.what());
    } catch (const std::bad_alloc&) {
      errors_unavailable_ = "its input does not fit in memory";
    }
  }

  Factorization f_;
  std::string method_;
  std::optional<double> relative_error_;
  bool signed_ = false;
  std::optional<DataSource> source_;
  std::optional<ComponentErrors> errors_;
  std::string errors_unavailable_;
};

}  // namespace

std::unique_ptr<Content> factorization_content(const h5::File& file) {
  return std::make_unique<FactorizationContent>(file);
}

}  // namespace aptk::view
