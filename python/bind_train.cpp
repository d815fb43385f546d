// flow4d.train and flow4d.export_checkpoint: training from Python, over flow4d::train_model.
#include <pybind11/stl.h>

#include <functional>
#include <map>

#include "arrays.h"
#include "flow4d/error.h"
#include "flow4d/train.h"

namespace flow4d::python {

namespace py = pybind11;

namespace {

using Setter = std::function<void(TrainOptions&, const py::handle&)>;

template <class T>
Setter set(T TrainOptions::*field) {
  return [field](TrainOptions& o, const py::handle& v) { o.*field = v.cast<T>(); };
}

// The module's path rules (python/arrays.h: str or os.PathLike, bytes refused), as train's flow4d.Error.
template <class F>
auto train_path(F&& read) {
  try {
    return read();
  } catch (const py::type_error& e) {
    throw Error(std::string("train: ") + e.what());
  }
}

std::string path_of(const py::handle& v, const char* what) {
  return train_path([&] { return path_arg(v, what); });
}

// One path or a list of them: logs, or directories standing for their .h5 logs; None for none. Bytes are a
// sequence too, but a path given as bytes, not a list of numbers: path_arg says so.
std::vector<std::string> paths(const py::handle& v, const char* what) {
  if (v.is_none()) return {};
  if (is_path(v) || py::isinstance<py::bytes>(v)) return {path_of(v, what)};
  if (!py::isinstance<py::sequence>(v))
    throw Error(std::string("train: ") + what + " must be a path or a list of paths (str or os.PathLike), got " +
                std::string(py::str(py::type::of(v).attr("__name__"))));
  return train_path([&] { return path_list_arg(v, what); });
}

// An option that names a file (init, checkpoint, csv): a path, as the positional ones.
Setter set_path(std::string TrainOptions::*field, const char* name) {
  return [field, name](TrainOptions& o, const py::handle& v) { o.*field = path_of(v, name); };
}

// Every option by the name of the CLI option, dashes as underscores (its TrainOptions field, val for val_logs).
const std::map<std::string, Setter>& setters() {
  static const std::map<std::string, Setter> s = {
      {"val", [](TrainOptions& o, const py::handle& v) { o.val_logs = paths(v, "val"); }},
      {"frames", set(&TrainOptions::frames)},
      {"steps", set(&TrainOptions::steps)},
      {"batch", set(&TrainOptions::batch)},
      {"lr", set(&TrainOptions::lr)},
      {"lr_min", set(&TrainOptions::lr_min)},
      {"cosine", set(&TrainOptions::cosine)},
      {"warmup", set(&TrainOptions::warmup)},
      {"clip", set(&TrainOptions::clip)},
      {"augment", set(&TrainOptions::augment)},
      {"reverse_time", set(&TrainOptions::reverse_time)},
      {"loss", set(&TrainOptions::loss)},
      {"seed", set(&TrainOptions::seed)},
      {"init", set_path(&TrainOptions::init, "init")},
      {"model", set(&TrainOptions::model)},
      {"block", set(&TrainOptions::block)},
      {"planes", set(&TrainOptions::planes)},
      {"num_layer", set(&TrainOptions::num_layer)},
      {"voxel_size", set(&TrainOptions::voxel_size)},
      {"val_every", set(&TrainOptions::val_every)},
      {"checkpoint_every", set(&TrainOptions::checkpoint_every)},
      {"log_every", set(&TrainOptions::log_every)},
      {"checkpoint", set_path(&TrainOptions::checkpoint, "checkpoint")},
      {"csv", set_path(&TrainOptions::csv, "csv")},
      {"force", set(&TrainOptions::force)},
      {"half", set(&TrainOptions::half)}};
  return s;
}

TrainOptions options_from(const py::handle& train, const py::handle& out, const py::kwargs& kw) {
  TrainOptions o;
  o.train_logs = paths(train, "train");
  o.out = path_of(out, "out");
  for (const auto& [key, value] : kw) {
    const std::string name = py::str(key);
    const auto it = setters().find(name);
    if (it == setters().end())
      throw Error("train: no option '" + name +
                  "' (the names are flow4d train's options, dashes as underscores: val, frames, steps, ...)");
    try {
      it->second(o, value);
    } catch (const py::cast_error&) {
      throw Error("train: option '" + name + "' cannot take " + std::string(py::str(py::type::of(value))));
    }
  }
  return o;
}

py::dict step_dict(const TrainStep& s) {
  return py::dict(py::arg("step") = s.step, py::arg("loss") = s.loss, py::arg("lr") = s.lr,
                  py::arg("grad_norm") = s.grad_norm, py::arg("seconds") = s.seconds, py::arg("points") = s.points,
                  py::arg("loss_slow") = s.group_mean[0], py::arg("loss_mid") = s.group_mean[1],
                  py::arg("loss_fast") = s.group_mean[2]);
}

py::dict train(const py::handle& train_logs, const py::handle& out, const py::object& progress, const py::kwargs& kw) {
  const TrainOptions o = options_from(train_logs, out, kw);
  // Runs with the GIL released; each step takes it back to call `progress` and to see Ctrl-C, so an
  // interrupted run stops at a step boundary and its last checkpoint resumes it.
  const TrainProgressFn each_step = [&progress](const TrainStep& s, int64_t total) {
    py::gil_scoped_acquire gil;
    if (PyErr_CheckSignals() != 0) throw py::error_already_set();
    if (!progress.is_none()) progress(step_dict(s), total);
  };
  TrainResult r;
  {
    py::gil_scoped_release release;
    r = train_model(o, each_step);
  }
  return py::dict(py::arg("first_step") = r.first_step, py::arg("steps") = r.steps, py::arg("seconds") = r.seconds,
                  py::arg("forward_seconds") = r.forward_seconds, py::arg("backward_seconds") = r.backward_seconds,
                  py::arg("optimizer_seconds") = r.optimizer_seconds);
}

}  // namespace

void bind_train(py::module_& m) {
  m.def(
      "train", &train, py::arg("train"), py::arg("out"), py::kw_only(), py::arg("progress") = py::none(),
      "Train Flow4D or DeltaFlow on the CPU (DeFlow loss, Adam) on logs with ground-truth flow and write the weights\n"
      "to `out`.\n"
      "train: a log, a directory of logs or a list of them. Options by keyword, as `flow4d train`'s with dashes as\n"
      "underscores (val, frames, steps, lr, cosine, augment, seed, init, model, ...). progress(step: dict, total:\n"
      "int) is called after every step. An existing checkpoint (out + '.ckpt') of the same run is resumed.");
  m.def(
      "export_checkpoint",
      [](const py::handle& checkpoint, const py::handle& out, bool half, bool force) {
        export_checkpoint(path_arg(checkpoint, "checkpoint"), path_arg(out, "out"), half, force);
      },
      py::arg("checkpoint"), py::arg("out"), py::arg("half") = false, py::arg("force") = false,
      "A run's checkpoint written as weights (what the run writes at that step).");
}

}  // namespace flow4d::python
