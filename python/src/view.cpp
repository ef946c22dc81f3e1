// aptk.view: aptk view's local web page from Python (a notebook shows the URL and keeps
// working while the page is open).
#include "aptk/view/view_server.h"
#include "common.h"

namespace aptk::python {

void bind_view(py::module_& m) {
  py::class_<view::ViewServer>(m, "ViewServer",
                               "aptk view's server for one file, serving on 127.0.0.1 in the background until stop()")
      .def_property_readonly("url", &view::ViewServer::url, "http://127.0.0.1:PORT/?token=TOKEN: open it in a browser")
      .def_property_readonly("port", &view::ViewServer::port)
      .def_property_readonly("kind", [](const view::ViewServer& s) { return s.content().kind(); },
                             "transport, shade_tree or factorization")
      .def("stop", &view::ViewServer::stop, py::call_guard<py::gil_scoped_release>())
      .def("__enter__", [](view::ViewServer& s) -> view::ViewServer& { return s; }, py::return_value_policy::reference)
      .def("__exit__", [](view::ViewServer& s, py::args) { s.stop(); }, py::call_guard<py::gil_scoped_release>())
      .def("__repr__", [](const view::ViewServer& s) { return "<aptk.ViewServer " + s.content().kind() + " at " + s.url() + ">"; });
  m.def(
      "view",
      [](const std::string& file, int port) {
        view::ViewOptions o;
        o.file = file;
        o.port = port;
        auto server = std::make_unique<view::ViewServer>(std::move(o));
        server->start();
        return server;
      },
      py::arg("file"), py::arg("port") = 0,
      "Serves FILE (a transport, shade tree or factorization) as aptk view does; returns the running "
      "server (its url; stop() or a with-block ends it). The same page and library calls as the CLI.");
}

}  // namespace aptk::python
