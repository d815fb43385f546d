#include "arrays.h"

#include <cmath>
#include <cstring>

namespace flow4d::python {

namespace {

std::string dtype_name(const py::array& a) { return py::str(a.dtype()).cast<std::string>(); }

std::string shape_of(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s += (i ? ", " : "") + std::to_string(a.shape(i));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

py::array as_array(const py::handle& obj, const std::string& what) {
  if (!py::isinstance<py::array>(obj))
    throw py::type_error(what + " must be a numpy array, got " + std::string(py::str(obj.get_type())));
  return py::reinterpret_borrow<py::array>(obj);
}

std::string type_name(const py::handle& obj) { return py::str(py::type::of(obj).attr("__name__")); }

}  // namespace

bool is_path(const py::handle& obj) {
  return py::isinstance<py::str>(obj) || (!py::isinstance<py::bytes>(obj) && py::hasattr(obj, "__fspath__"));
}

std::string path_arg(const py::handle& obj, const std::string& what) {
  py::object p = py::reinterpret_borrow<py::object>(obj);
  if (!py::isinstance<py::str>(p) && py::hasattr(p, "__fspath__")) p = p.attr("__fspath__")();
  if (py::isinstance<py::str>(p)) return p.cast<std::string>();
  if (py::isinstance<py::bytes>(p) || py::isinstance<py::bytearray>(p))
    throw py::type_error(what + " must be a path as str or os.PathLike (pathlib.Path), got " + type_name(p) + " " +
                         std::string(py::repr(p)) + ": decode it first (os.fsdecode(b))");
  throw py::type_error(what + " must be a path (str or os.PathLike such as pathlib.Path), got " + type_name(obj));
}

std::string optional_path_arg(const py::handle& obj, const std::string& what) {
  return obj.is_none() ? std::string() : path_arg(obj, what);
}

std::vector<std::string> path_list_arg(const py::handle& obj, const std::string& what) {
  if (is_path(obj) || py::isinstance<py::bytes>(obj)) return {path_arg(obj, what)};
  if (!py::isinstance<py::sequence>(obj))
    throw py::type_error(what + " must be a path (str or os.PathLike) or a list of them, got " + type_name(obj));
  std::vector<std::string> out;
  size_t i = 0;
  for (const py::handle item : obj) out.push_back(path_arg(item, what + "[" + std::to_string(i++) + "]"));
  return out;
}

py::array_t<float> points_array(const py::handle& obj, const std::string& what, bool allow_nonfinite) {
  const py::array a = as_array(obj, what);
  if (!a.dtype().is(py::dtype::of<float>()))
    throw py::type_error(what + " must be float32, got " + dtype_name(a) + " (use .astype(numpy.float32))");
  if (a.ndim() != 2 || a.shape(1) != 3) throw py::value_error(what + " must have shape (N, 3), got " + shape_of(a));
  auto c = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(a);  // a view when already contiguous
  const float* p = c.data();
  for (py::ssize_t i = 0; i < c.size() && !allow_nonfinite; ++i)
    if (!std::isfinite(p[i]))
      throw py::value_error(what + " has a non-finite value at point " + std::to_string(i / 3) +
                            " (NaN or Inf); drop or fix such points");
  return c;
}

std::array<float, 16> pose_array(const py::handle& obj, const std::string& what) {
  const py::array a = as_array(obj, what);
  if (!a.dtype().is(py::dtype::of<float>()) && !a.dtype().is(py::dtype::of<double>()))
    throw py::type_error(what + " must be float32 or float64, got " + dtype_name(a));
  if (a.ndim() != 2 || a.shape(0) != 4 || a.shape(1) != 4)
    throw py::value_error(what + " must have shape (4, 4), got " + shape_of(a));
  const auto d = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(a);
  std::array<float, 16> pose{};
  for (int i = 0; i < 16; ++i) {
    if (!std::isfinite(d.data()[i])) throw py::value_error(what + " has a non-finite entry");
    pose[i] = float(d.data()[i]);
  }
  return pose;
}

py::array_t<uint8_t> mask_array(const py::handle& obj, size_t n, const std::string& what) {
  const py::array a = as_array(obj, what);
  if (!a.dtype().is(py::dtype::of<bool>()) && !a.dtype().is(py::dtype::of<uint8_t>()))
    throw py::type_error(what + " must be bool or uint8, got " + dtype_name(a));
  if (a.ndim() != 1 || size_t(a.shape(0)) != n)
    throw py::value_error(what + " must have shape (" + std::to_string(n) + ",) like its points, got " + shape_of(a));
  py::array_t<uint8_t> out{py::ssize_t(n)};
  const py::array c = py::array::ensure(a, py::array::c_style);
  std::memcpy(out.mutable_data(), c.data(), n);
  return out;
}

py::array_t<float> float_array(const std::vector<float>& v, size_t cols) {
  py::array_t<float> a({py::ssize_t(v.size() / cols), py::ssize_t(cols)});
  std::memcpy(a.mutable_data(), v.data(), v.size() * sizeof(float));
  return a;
}

py::array_t<float> flow_array(const std::vector<float>& flow) { return float_array(flow, 3); }

py::array_t<bool> bool_array(const std::vector<uint8_t>& v) {
  py::array_t<bool> a(py::ssize_t(v.size()));
  bool* p = a.mutable_data();
  for (size_t i = 0; i < v.size(); ++i) p[i] = v[i] != 0;
  return a;
}

py::array_t<uint8_t> uint8_array(const std::vector<uint8_t>& v) {
  py::array_t<uint8_t> a(py::ssize_t(v.size()));
  std::memcpy(a.mutable_data(), v.data(), v.size());
  return a;
}

py::dict prediction_dict(const Prediction& p) {
  py::dict d;
  d["timestamp"] = p.timestamp;
  d["flow"] = flow_array(p.flow);
  d["is_dynamic"] = bool_array(p.is_dynamic);
  d["sites"] = p.sites;
  py::dict stages;
  for (const auto& s : p.stages) stages[py::str(s.stage)] = s.ms;
  d["stages"] = stages;
  d["warnings"] = p.warnings;
  d["ground"] = p.ground.empty() ? py::object(py::none()) : py::object(bool_array(p.ground));
  if (p.check) {
    py::dict c;
    c["flow_max_abs"] = p.check->flow_max_abs;
    c["passed"] = p.check->passed;
    py::list layers;
    for (const auto& l : p.check->layers)
      layers.append(py::dict(py::arg("layer") = l.layer, py::arg("values") = l.values, py::arg("max_abs") = l.max_abs,
                             py::arg("max_rel") = l.max_rel));
    c["layers"] = layers;
    d["check"] = c;
  } else {
    d["check"] = py::none();
  }
  return d;
}

}  // namespace flow4d::python
