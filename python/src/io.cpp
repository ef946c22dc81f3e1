// aptk's HDF5 files from Python: datasets as numpy arrays (the layout h5py reads and
// writes), and every result type by what the file holds.
#include "aptk/acquisition/acquire_transport.h"
#include "aptk/acquisition/transport_io.h"
#include "aptk/algorithms/brdf_fit_io.h"
#include "aptk/algorithms/clustered_pca_io.h"
#include "aptk/algorithms/factorization_io.h"
#include "aptk/algorithms/hmatrix/h2matrix_io.h"
#include "aptk/algorithms/hmatrix/hmatrix_io.h"
#include "aptk/algorithms/materials_io.h"
#include "aptk/algorithms/rbf_io.h"
#include "aptk/algorithms/reflectance_sharing_io.h"
#include "aptk/algorithms/shade_tree.h"
#include "aptk/algorithms/tucker.h"
#include "aptk/core/data_matrix.h"
#include "aptk/core/error.h"
#include "aptk/core/h5file.h"
#include "aptk/core/provenance.h"
#include "common.h"

namespace aptk::python {

using detail::concat;

namespace {

template <class T>
py::array tensor_array(const Tensor<T>& t) {
  std::vector<py::ssize_t> shape(t.shape().begin(), t.shape().end());
  return py::array_t<T>(shape, t.data());
}

/// A dataset in its own element type where numpy has it (float32 stays float32).
py::array read_dataset(const h5::File& f, const std::string& dataset) {
  const std::string type = f.info(dataset).type;
  if (type == "float32") return tensor_array(f.read<float>(dataset));
  if (type == "int64" || type == "int32") return tensor_array(f.read<std::int64_t>(dataset));
  if (type == "uint8") return tensor_array(f.read<std::uint8_t>(dataset));
  if (type == "uint16") return tensor_array(f.read<std::uint16_t>(dataset));
  return tensor_array(f.read<double>(dataset));
}

template <class T>
void write_array(h5::File& f, const std::string& dataset, const py::array& a, const std::vector<std::string>& axes) {
  const auto c = numeric_array<T>(a, "save");
  Shape shape(c.shape(), c.shape() + c.ndim());
  f.write(dataset, Tensor<T>(shape, std::vector<T>(c.data(), c.data() + c.size()), axes));
}

void write_any_array(h5::File& f, const std::string& dataset, const py::array& a, const std::string& axes) {
  const std::vector<std::string> names = split_axes(axes);
  if (!names.empty() && names.size() != std::size_t(a.ndim()))
    throw InputError(concat("save: axes '", axes, "' name ", names.size(), " axes of a ", a.ndim(), "-D array"));
  const char kind = a.dtype().kind();
  const auto size = a.dtype().itemsize();
  if (kind == 'f' && size == 4) return write_array<float>(f, dataset, a, names);
  if (kind == 'i' || kind == 'b') return write_array<std::int64_t>(f, dataset, a, names);
  if (kind == 'u' && size == 1) return write_array<std::uint8_t>(f, dataset, a, names);
  if (kind == 'u' && size == 2) return write_array<std::uint16_t>(f, dataset, a, names);
  write_array<double>(f, dataset, a, names);
}

/// What an aptk file holds, read as its result type; a plain data file gives its default dataset.
py::object load_file(const std::string& path) {
  const h5::File f = h5::File::open(path);
  if (f.exists("/transport") || f.exists("/symmetric_scene"))
    return py::cast(acquisition::read_simulation_source(path));
  if (f.string_attribute("/", "kind").value_or("") == "shade-tree") return py::cast(read_shade_tree(f));
  const std::string model = f.string_attribute("/", "model").value_or("");
  if (model == "rbf") return py::cast(read_rbf(f));
  if (model == "reflectance-sharing") return py::cast(read_shared_reflectance(f));
  if (f.is_dataset("/core") && f.exists("/factors")) return py::cast(read_tucker_result(f));
  if (f.is_dataset("/W") && f.is_dataset("/H")) return py::cast(read_factorization(f, "/"));
  if (hierarchical_matrix_kind(f) == "h2matrix") return py::cast(read_h2matrix(f));
  if (f.is_dataset("/blocks") && f.exists("/row_tree")) return py::cast(read_hmatrix(f));
  if (f.is_dataset("/labels") && f.exists("/materials")) return py::cast(read_lensch_materials(f));
  if (f.is_dataset("/labels") && f.exists("/bases")) return py::cast(read_clustered_pca(f));
  if (f.is_dataset("/params") && f.has_attribute("/params", "model"))
    return f.shape("/params").size() == 3 ? py::cast(read_svbrdf_fit(f)) : py::cast(read_brdf_fit(f));
  return read_dataset(f, default_dataset(f));
}

/// Writes a result object with its library writer; false when `obj` is not one.
bool write_result(h5::File& f, const py::handle obj) {
  if (py::isinstance<Factorization>(obj)) write_factorization(f, "/", obj.cast<const Factorization&>());
  else if (py::isinstance<TuckerResult>(obj)) write_tucker(f, obj.cast<const TuckerResult&>());
  else if (py::isinstance<ShadeTree>(obj)) write_shade_tree(f, obj.cast<const ShadeTree&>());
  else if (py::isinstance<RbfInterpolator>(obj)) write_rbf(f, obj.cast<const RbfInterpolator&>());
  else if (py::isinstance<SharedReflectance>(obj)) write_shared_reflectance(f, obj.cast<const SharedReflectance&>());
  else if (py::isinstance<HMatrix>(obj)) write_hmatrix(f, obj.cast<const HMatrix&>());
  else if (py::isinstance<H2Matrix>(obj)) write_h2matrix(f, obj.cast<const H2Matrix&>());
  else if (py::isinstance<LenschResult>(obj)) write_lensch_materials(f, obj.cast<const LenschResult&>());
  else if (py::isinstance<ClusteredPcaResult>(obj)) write_clustered_pca(f, obj.cast<const ClusteredPcaResult&>());
  else if (py::isinstance<SvbrdfFit>(obj)) write_svbrdf_fit(f, obj.cast<const SvbrdfFit&>());
  else if (py::isinstance<BrdfFit>(obj)) write_brdf_fit(f, obj.cast<const BrdfFit&>());
  else if (py::isinstance<acquisition::TransportFile>(obj)) write_transport(f, obj.cast<const acquisition::TransportFile&>());
  else return false;
  return true;
}

}  // namespace

void bind_io(py::module_& m) {
  m.def(
      "load",
      [](const py::object& spec) -> py::object {
        const auto [file, dataset] = h5::parse_dataset_spec(path_string(spec));
        if (!dataset.empty()) return read_dataset(h5::File::open(file), dataset);
        return load_file(file);
      },
      py::arg("spec"),
      "Reads FILE.h5:/dataset (or FILE.h5:dataset) as a numpy array in the dataset's own type, or FILE.h5 as\n"
      "what it holds: a Transport, Factorization, TuckerResult, ShadeTree, Rbf, SharedReflectance, HMatrix, H2Matrix,\n"
      "LenschMaterials, ClusteredPca, SvbrdfFit or BrdfFit, else its default dataset.");
  m.def(
      "axes",
      [](const py::object& spec) {
        const auto [file, dataset] = h5::parse_dataset_spec(path_string(spec));
        const h5::File f = h5::File::open(file);
        return split_axes(f.string_attribute(dataset.empty() ? default_dataset(f) : dataset, "axes").value_or(""));
      },
      py::arg("spec"), "The axis names of a dataset (its axes attribute), or [].");
  m.def(
      "save",
      [](const py::object& file, py::object what, std::string dataset, std::string axes) {
        const std::string path = path_string(file);
        h5::write_atomically(path, [&](h5::File& f) {
          if (py::isinstance<py::dict>(what)) {  // {"/svbrdf": array, ...}; axes: {"/svbrdf": "y,x,..."} or ""
            for (const auto& [name, array] : what.cast<py::dict>())
              write_any_array(f, name.cast<std::string>(), py::array::ensure(array), "");
          } else if (!write_result(f, what)) {
            const py::array a = py::array::ensure(what);
            if (!a) throw InputError("save: expected a numpy array, a dict of arrays or an aptk result");
            write_any_array(f, dataset, a, axes);
          }
          write_provenance(f, "/", make_provenance("aptk python"));
        });
      },
      py::arg("path"), py::arg("what"), py::kw_only(), py::arg("dataset") = "/X", py::arg("axes") = "",
      "Writes an array (as `dataset`, with its `axes` attribute, e.g. 'y,x,light,view,channel'), a dict of\n"
      "arrays, or an aptk result with the layout of docs/file-format.md; through a temporary renamed into place.");
}

}  // namespace aptk::python
