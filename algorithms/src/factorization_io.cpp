#include "aptk/algorithms/factorization_io.h"

#include <optional>

#include "aptk/core/atomic_file.h"
#include "aptk/core/error.h"
#include "aptk/core/plot.h"

namespace aptk {

namespace {
std::string join(std::string_view group, std::string_view name) {
  std::string g(group);
  if (g.empty() || g.back() != '/') g += '/';
  return g + std::string(name);
}
}  // namespace

void write_history(h5::File& file, const std::string& dataset, const std::vector<IterationRecord>& history) {
  Eigen::MatrixXd hist(Eigen::Index(history.size()), 4);
  for (std::size_t i = 0; i < history.size(); ++i) {
    const auto& h = history[i];
    hist.row(Eigen::Index(i)) << h.iteration, h.objective, h.relative_error, h.seconds;
  }
  file.write_matrix(dataset, hist);
  file.set_attribute(dataset, "columns", "iteration,objective,relative_error,seconds");
}

std::vector<IterationRecord> read_history(const h5::File& file, const std::string& dataset) {
  std::vector<IterationRecord> history;
  if (!file.is_dataset(dataset)) return history;
  const Eigen::MatrixXd h = file.read_matrix(dataset);
  if (h.cols() != 4) return history;
  for (Eigen::Index i = 0; i < h.rows(); ++i) {
    if (!(h(i, 0) >= 0 && h(i, 0) <= INT32_MAX))  // checked before the cast: 1e300 or NaN must not reach it
      throw InputError(detail::concat(file.where(dataset), ": row ", i, " has iteration ", h(i, 0),
                                      ", expected a count in 0..", INT32_MAX));
    history.push_back({int(h(i, 0)), h(i, 1), h(i, 2), h(i, 3)});
  }
  return history;
}

void write_factorization(h5::File& file, std::string_view group, const Factorization& f) {
  file.create_group(group);
  file.write_matrix(join(group, "W"), f.W);
  file.write_matrix(join(group, "H"), f.H);
  write_history(file, join(group, "history"), f.history);
  if (f.singular_values.size()) file.write_vector(join(group, "singular_values"), f.singular_values);
  if (f.explained_variance_ratio.size())
    file.write_vector(join(group, "explained_variance_ratio"), f.explained_variance_ratio);
  if (f.mean.size()) file.write_vector(join(group, "mean"), f.mean.transpose());
  if (!f.labels.empty()) {
    Tensor<std::int64_t> labels({f.labels.size()});
    for (std::size_t i = 0; i < f.labels.size(); ++i) labels[i] = f.labels[i];
    file.write(join(group, "labels"), labels);
    file.set_attribute(group, "inertia", f.inertia);
  }
  write_summary(file, group, f.summary);
}

Factorization read_factorization(const h5::File& file, std::string_view group) {
  Factorization f;
  f.W = file.read_matrix(join(group, "W"));
  f.H = file.read_matrix(join(group, "H"));
  if (f.W.cols() != f.H.rows())
    throw InputError(detail::concat(file.where(group), ": W is ", f.W.rows(), "x", f.W.cols(), " but H is ",
                                    f.H.rows(), "x", f.H.cols(), "; expected W's columns to equal H's rows"));
  f.history = read_history(file, join(group, "history"));
  if (file.exists(join(group, "singular_values"))) f.singular_values = file.read_vector(join(group, "singular_values"));
  if (file.exists(join(group, "explained_variance_ratio")))
    f.explained_variance_ratio = file.read_vector(join(group, "explained_variance_ratio"));
  if (file.exists(join(group, "mean"))) f.mean = file.read_vector(join(group, "mean")).transpose();
  if (file.exists(join(group, "labels"))) {
    const auto labels = file.read<std::int64_t>(join(group, "labels"));
    for (std::size_t i = 0; i < labels.size(); ++i) {
      if (labels[i] < 0 || labels[i] >= f.H.rows())  // a label names one of H's rows (the cluster centres)
        throw InputError(detail::concat(file.where(join(group, "labels")), ": entry ", i, " is ", labels[i],
                                        ", expected a cluster in 0..", f.H.rows() - 1));
      f.labels.push_back(int(labels[i]));
    }
  }
  f.summary = read_summary(file, group);
  if (auto v = file.number_attribute(group, "inertia")) f.inertia = *v;
  return f;
}

void save_factorization(const std::string& path, const Factorization& f, const DataSource& source,
                                   double relative_error, const Provenance& provenance, const Communicator& comm) {
  const bool distributed = comm.size() > 1;
  std::vector<int> labels;  // k-means: every process's labels, on rank 0
  if (distributed && comm.max(f.labels.empty() ? 0.0 : 1.0) > 0) {
    const std::vector<double> mine(f.labels.begin(), f.labels.end());
    const std::vector<double> all = comm.gather(mine, 0);
    labels.assign(all.begin(), all.end());
  }
  std::optional<AtomicOutput> out;
  std::string temporary;
  collectively(comm, [&] {
    if (!comm.is_root()) return;
    out.emplace(path);
    temporary = out->temporary_string();
    h5::File file = h5::File::create(temporary);
    if (distributed) {
      Factorization rest = f;  // all but W's rows, which their processes write
      rest.W.resize(0, f.H.rows());
      if (!labels.empty()) rest.labels = labels;
      write_factorization(file, "/", rest);
      h5::WriteOptions contiguous;
      contiguous.compress_above_bytes = SIZE_MAX;
      contiguous.allocate_early = true;
      file.remove("/W");
      file.create_dataset("/W", {source.rows.total, std::size_t(f.H.rows())}, h5::DType::Float64, contiguous);
    } else {
      write_factorization(file, "/", f);
    }
    file.set_attribute("/", "relative_error", relative_error);
    source.write_attributes(file, "/");
    write_provenance(file, "/", provenance);
    file.close();  // reports a failed last write (a full disk) before anything is committed
  });
  if (distributed) {
    comm.broadcast(temporary, 0);
    write_distributed_rows(temporary, "/W", f.W, source.rows, comm);
  }
  collectively(comm, [&] {
    if (comm.is_root()) out->commit();
  });
}

void write_convergence_plot(const std::string& path, const std::vector<const Factorization*>& runs,
                            const std::vector<std::string>& labels) {
  std::vector<PlotSeries> series;
  for (std::size_t r = 0; r < runs.size(); ++r) {
    PlotSeries s;
    s.label = r < labels.size() ? labels[r] : runs[r]->summary.method;
    for (const auto& h : runs[r]->history) {
      s.x.push_back(h.iteration);
      s.y.push_back(h.relative_error);
    }
    s.markers = s.x.size() < 30;
    series.push_back(std::move(s));
  }
  PlotOptions o;
  o.title = "Convergence";
  o.x_label = "iteration";
  o.y_label = "relative error ||X - WH|| / ||X||";
  o.log_y = true;
  write_png(path, plot(series, o));
}

}  // namespace aptk
