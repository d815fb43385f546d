// The `flow4d` Python module: Flow4D scene flow on any Vulkan device, numpy in and out.
#include <pybind11/pybind11.h>

#include "flow4d/error.h"
#include "flow4d/version.h"

namespace flow4d::python {
namespace py = pybind11;
void bind_engine(py::module_& m);
void bind_tools(py::module_& m);
void bind_train(py::module_& m);
void bind_commands(py::module_& m);
}  // namespace flow4d::python

PYBIND11_MODULE(flow4d, m) {
  namespace py = pybind11;
  m.doc() = "Flow4D LiDAR scene flow on any Vulkan device (flow4d-vk)";
  m.attr("__version__") = FLOW4D_VERSION_STRING;
  // The library's own errors (bad files, bad input, no device) keep their message.
  py::register_exception<flow4d::Error>(m, "Error", PyExc_RuntimeError);
  flow4d::python::bind_engine(m);
  flow4d::python::bind_tools(m);
  flow4d::python::bind_train(m);
  flow4d::python::bind_commands(m);
}
