#pragma once
// numpy <-> the engine's arrays, with every check a Python user should get as a ValueError or TypeError
// instead of a wrong answer.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <string>
#include <vector>

#include "flow4d/engine.h"

namespace flow4d::python {

namespace py = pybind11;

// A float32 (N, 3) C-contiguous array (with finite values unless `allow_nonfinite`); `what` names it in
// messages ("points[2]").
py::array_t<float> points_array(const py::handle& obj, const std::string& what, bool allow_nonfinite = false);
// A (4, 4) float32 or float64 pose with finite values, row-major.
std::array<float, 16> pose_array(const py::handle& obj, const std::string& what);
// A bool or uint8 (N,) mask as uint8 (a copy: numpy's bool is one byte of 0/1, uint8 passes as is).
py::array_t<uint8_t> mask_array(const py::handle& obj, size_t n, const std::string& what);

py::array_t<float> flow_array(const std::vector<float>& flow);             // (N, 3) float32
py::array_t<bool> bool_array(const std::vector<uint8_t>& v);               // (N,) bool
py::array_t<uint8_t> uint8_array(const std::vector<uint8_t>& v);           // (N,) uint8
py::array_t<float> float_array(const std::vector<float>& v, size_t cols);  // (N, cols) float32
py::dict prediction_dict(const Prediction& p);

// Paths, as every binding takes them: a str or an os.PathLike (pathlib.Path), as os.fspath gives it. Anything
// else raises TypeError naming `what`, the type given and what to pass; bytes too (the library's paths are
// text: decode them first), though os.fspath would pass them.
std::string path_arg(const py::handle& obj, const std::string& what);
// The same where a path is optional: None or "" give "".
std::string optional_path_arg(const py::handle& obj, const std::string& what);
// One path, or a sequence of them (a list, a tuple; `what[i]` in messages).
std::vector<std::string> path_list_arg(const py::handle& obj, const std::string& what);
// Whether `obj` is something path_arg takes (a str or an os.PathLike that is not bytes-like).
bool is_path(const py::handle& obj);

}  // namespace flow4d::python
