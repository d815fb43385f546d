// flow4d.Model, flow4d.Engine and flow4d.list_devices.
#include <pybind11/stl.h>

#include <filesystem>

#include "arrays.h"
#include "flow4d/device.h"
#include "flow4d/error.h"
#include "flow4d/log.h"
#include "flow4d/model.h"
#include "flow4d/opensceneflow.h"
#include "flow4d/sweeps.h"

namespace flow4d::python {

namespace {

py::dict info_dict(const ModelInfo& i) {
  py::dict d;
  d["frames"] = i.frames;
  d["range_min"] = i.range_min;
  d["range_max"] = i.range_max;
  d["voxel_size"] = i.voxel_size;
  d["grid"] = i.grid;
  d["model"] = i.model;
  d["description"] = i.description;
  d["block"] = i.block;
  d["parameters"] = i.parameters;
  d["convs"] = i.convs;
  d["source"] = i.source;
  d["untrained"] = i.untrained;
  return d;
}

std::vector<py::handle> sequence(const py::object& obj, const char* what) {
  if (!py::isinstance<py::sequence>(obj) || py::isinstance<py::array>(obj) || py::isinstance<py::str>(obj))
    throw py::type_error(std::string(what) + " must be a list with one array per frame");
  std::vector<py::handle> out;
  for (const py::handle h : py::reinterpret_borrow<py::sequence>(obj)) out.push_back(h);
  return out;
}

// The window's arrays, checked, kept alive while the engine reads them without the GIL.
struct Window {
  std::vector<py::array_t<float>> points;
  std::vector<py::array_t<uint8_t>> ground;
  std::vector<FrameView> views;
};

Window make_window(const py::object& points, const py::object& poses, const py::object& ground,
                   const py::object& timestamps) {
  const auto p = sequence(points, "points"), q = sequence(poses, "poses");
  if (p.size() != q.size())
    throw py::value_error("points has " + std::to_string(p.size()) + " frames, poses " + std::to_string(q.size()));
  std::vector<py::handle> g, t;
  if (!ground.is_none()) g = sequence(ground, "ground");
  if (!timestamps.is_none()) t = sequence(timestamps, "timestamps");
  if (!g.empty() && g.size() != p.size())
    throw py::value_error("ground has " + std::to_string(g.size()) + " frames, points " + std::to_string(p.size()));
  if (!t.empty() && t.size() != p.size())
    throw py::value_error("timestamps has " + std::to_string(t.size()) + " entries, points " +
                          std::to_string(p.size()));
  Window w;
  for (size_t f = 0; f < p.size(); ++f) {
    const std::string i = "[" + std::to_string(f) + "]";
    w.points.push_back(points_array(p[f], "points" + i));
    const size_t n = size_t(w.points.back().shape(0));
    w.ground.push_back(g.empty() || g[f].is_none() ? py::array_t<uint8_t>(0) : mask_array(g[f], n, "ground" + i));
    FrameView v;
    v.points = {w.points.back().data(), 3 * n};
    v.pose = pose_array(q[f], "poses" + i);
    if (w.ground.back().size() > 0) v.ground = {w.ground.back().data(), n};
    v.timestamp = t.empty() ? std::to_string(f) : py::str(t[f]).cast<std::string>();
    w.views.push_back(std::move(v));
  }
  return w;
}

EngineOptions engine_options(const std::string& backend, const std::string& device, bool check, double tolerance,
                             bool profile, bool validation, size_t max_points, const std::string& ground,
                             const py::object& ground_z, const std::string& precision = "fp32") {
  EngineOptions o{backend_from_string(backend), device, check, tolerance, profile, validation, max_points};
  o.precision = precision_from_string(precision);
  if (ground != "given" && ground != "auto" && ground != "none")
    throw py::value_error("ground must be 'given', 'auto' or 'none'");
  o.ground = ground == "auto" ? GroundMode::Auto : ground == "none" ? GroundMode::None : GroundMode::Given;
  if (!ground_z.is_none()) o.ground_params.ground_z = ground_z.cast<float>();
  return o;
}

// Model(path)'s file. A directory opens as a stream whose size reads as 2^63 - 1, which the weights
// reader then reports as the file's size: say what it is instead.
std::string weights_path(const py::handle& obj) {
  const std::string path = path_arg(obj, "path");
  if (std::filesystem::is_directory(path))
    throw Error("weights '" + path + "' is a directory, not a weights file: pass the .safetensors file itself " +
                "(tools/convert_checkpoint.py writes one)");
  return path;
}

py::dict summary_dict(const LogSummary& s) {
  return py::dict(py::arg("frames") = s.frames, py::arg("check_passed") = s.check_passed,
                  py::arg("worst_check_diff") = s.worst_check_diff, py::arg("seconds") = s.seconds);
}

}  // namespace

void bind_engine(py::module_& m) {
  py::class_<Model>(m, "Model", "Flow4D or DeltaFlow weights (a .safetensors file from tools/convert_checkpoint.py).")
      .def(py::init([](const py::handle& path) { return Model::load(weights_path(path)); }), py::arg("path"))
      .def_static("untrained", &Model::untrained, py::arg("frames") = 5, py::arg("seed") = 1,
                  py::arg("block") = "STDB-P",
                  "Deterministic pseudo-random weights of the official shapes (no meaningful flow).")
      .def_static("untrained_deltaflow", &Model::untrained_deltaflow, py::arg("frames") = 5, py::arg("seed") = 1,
                  "The same for DeltaFlow (OpenSceneFlow's default configuration).")
      .def_property_readonly("info", [](const Model& model) { return info_dict(model.info()); })
      .def("__repr__", [](const Model& model) {
        return "<flow4d.Model " + model.info().source + ", " + std::to_string(model.info().frames) + " frames>";
      });

  py::class_<Engine>(m, "Engine",
                     "A model on one device. Calls from several threads take turns; one Engine per thread runs "
                     "them in parallel.")
      .def(py::init([](const Model& model, const std::string& backend, const std::string& device, bool check,
                       double tolerance, bool profile, bool validation, size_t max_points, const std::string& ground,
                       const py::object& ground_z, const std::string& precision) {
             const EngineOptions o = engine_options(backend, device, check, tolerance, profile, validation, max_points,
                                                    ground, ground_z, precision);
             py::gil_scoped_release release;
             return std::make_unique<Engine>(model, o);
           }),
           py::arg("model"), py::kw_only(), py::arg("backend") = "vulkan", py::arg("device") = "",
           py::arg("check") = false, py::arg("check_tolerance") = 1e-4, py::arg("profile") = false,
           py::arg("validation") = false, py::arg("max_points") = 2000000, py::arg("ground") = "given",
           py::arg("ground_z") = py::none(), py::arg("precision") = "fp32")
      .def(
          "predict",
          [](Engine& e, const py::object& points, const py::object& poses, const py::object& ground,
             const py::object& timestamps) {
            const Window w = make_window(points, poses, ground, timestamps);
            Prediction p;
            {
              // Engine::predict takes the engine's lock only now, without the GIL: a thread waiting for the
              // engine holds no GIL, so threads sharing one Engine take turns instead of deadlocking.
              py::gil_scoped_release release;
              p = e.predict(w.views);
            }
            return prediction_dict(p);
          },
          py::arg("points"), py::arg("poses"), py::arg("ground") = py::none(), py::arg("timestamps") = py::none(),
          "Scene flow of the window's second to last frame: dict with flow (N, 3) float32, is_dynamic (N,) bool, ...")
      .def(
          "predict_log",
          [](Engine& e, const py::object& input, const py::handle& output, bool force, size_t first, size_t last,
             const py::object& progress) {
            // A path names an .h5 log; a flow4d.OpenSceneFlowLog or flow4d.SweepDirectory is used as it is.
            std::unique_ptr<OpenSceneFlowLog> opened;
            FrameSource* source = nullptr;
            std::string protect;
            if (is_path(input) || py::isinstance<py::bytes>(input)) {
              protect = path_arg(input, "input");
              opened = std::make_unique<OpenSceneFlowLog>(protect);
              source = opened.get();
            } else if (py::isinstance<OpenSceneFlowLog>(input)) {
              source = &input.cast<OpenSceneFlowLog&>();
              protect = source->name();
            } else if (py::isinstance<SweepDirectory>(input)) {
              source = &input.cast<SweepDirectory&>();
            } else {
              throw py::type_error(
                  "input must be a path (str or os.PathLike), a flow4d.OpenSceneFlowLog or a "
                  "flow4d.SweepDirectory, got " +
                  std::string(py::str(py::type::of(input).attr("__name__"))));
            }
            std::vector<std::string> inputs = source->files();  // never written over, force or not
            inputs.push_back(protect);
            if (!e.model_info().untrained) inputs.push_back(e.model_info().source);
            FlowFileSink sink(path_arg(output, "output"), force, inputs);
            // After every frame: Ctrl-C (a pending KeyboardInterrupt) or an exception `progress` raises ends
            // the run there, the output uncommitted and removed.
            const ProgressFn report = [&progress](size_t done, size_t total, const Prediction& p) {
              py::gil_scoped_acquire acquire;
              if (PyErr_CheckSignals() != 0) throw py::error_already_set();
              if (!progress.is_none()) progress(done, total, p.timestamp);
            };
            LogSummary summary;
            {
              py::gil_scoped_release release;
              summary = predict_log(e, *source, sink, {first, last}, report);
            }
            return summary_dict(summary);
          },
          py::arg("input"), py::arg("output"), py::kw_only(), py::arg("force") = false, py::arg("first") = 0,
          py::arg("last") = SIZE_MAX, py::arg("progress") = py::none(),
          "Every frame of a log (a path, an OpenSceneFlowLog or a SweepDirectory) into an .h5 flow file, as "
          "`flow4d infer` writes it; progress(done, total, timestamp) is called after each frame.")
      .def_property_readonly("device",
                             [](const Engine& e) {
                               py::gil_scoped_release release;  // waits for the engine's lock without the GIL
                               return e.device_name();
                             })
      .def_property_readonly("model_info", [](const Engine& e) { return info_dict(e.model_info()); })
      .def("profile_table", &Engine::profile_table, py::arg("top_layers") = 12,
           py::call_guard<py::gil_scoped_release>())  // waits for the engine's lock without the GIL
      .def(
          "write_trace",
          [](const Engine& e, const py::handle& path, bool force) { e.write_trace(path_arg(path, "path"), force); },
          py::arg("path"), py::kw_only(), py::arg("force") = false);

  m.def("list_devices", [] {
    py::list out;
    for (const DeviceInfo& d : list_devices())
      out.append(py::dict(py::arg("index") = d.index, py::arg("name") = d.name, py::arg("type") = d.type,
                          py::arg("usable") = d.usable, py::arg("api_version") = d.api_version));
    return out;
  });
  m.def("backends", &backend_names, "The backends this build offers, by name (Engine's backend=).");
}

}  // namespace flow4d::python
