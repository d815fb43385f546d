// The commands' public calls from Python, by the same names and with the commands' options as keyword
// arguments: selftest, tune, synthesize_log, transform_log, render_frame and write_submission
// (evaluate_split is with the other metrics, in bind_tools.cpp). Each releases the GIL while it works.
#include <pybind11/functional.h>
#include <pybind11/stl.h>

#include "arrays.h"
#include "flow4d/render.h"
#include "flow4d/selftest.h"
#include "flow4d/submission.h"
#include "flow4d/synth.h"
#include "flow4d/transform.h"
#include "flow4d/tune.h"

namespace flow4d::python {

namespace py = pybind11;

namespace {

py::dict selftest_dict(const SelftestReport& r) {
  py::list checks;
  for (const SelftestCheck& c : r.checks)
    checks.append(py::dict(py::arg("op") = c.op, py::arg("size") = c.size, py::arg("measure") = c.measure,
                           py::arg("passed") = c.pass, py::arg("gpu_ms") = c.gpu_ms));
  return py::dict(py::arg("device") = r.device, py::arg("device_type") = r.device_type, py::arg("checks") = checks,
                  py::arg("validation") = r.validation, py::arg("validation_errors") = r.validation_errors,
                  py::arg("validation_warnings") = r.validation_warnings, py::arg("failed") = r.failed,
                  py::arg("passed") = r.passed());
}

py::dict tune_dict(const TuneReport& r) {
  py::list shapes;
  for (const TuneShape& s : r.shapes)
    shapes.append(py::dict(py::arg("shape") = s.shape, py::arg("fastest") = s.fastest, py::arg("kept") = s.kept));
  return py::dict(py::arg("device") = r.device, py::arg("path") = r.path, py::arg("default_variant") = r.fallback,
                  py::arg("default_ms") = r.default_ms, py::arg("per_shape_ms") = r.per_shape_ms,
                  py::arg("uniform") = r.uniform, py::arg("uniform_ms") = r.uniform_ms, py::arg("chosen") = r.chosen,
                  py::arg("shapes") = shapes, py::arg("measured") = r.measured, py::arg("not_default") = r.not_default,
                  py::arg("in_file") = r.in_file);
}

void bind_device_commands(py::module_& m) {
  m.def(
      "selftest",
      [](const std::string& device, uint32_t seed, bool av2_scale, bool validation) {
        SelftestReport r;
        {
          py::gil_scoped_release release;
          r = selftest({device, seed, av2_scale, validation});
        }
        return selftest_dict(r);
      },
      py::kw_only(), py::arg("device") = "", py::arg("seed") = 1, py::arg("av2_scale") = false,
      py::arg("validation") = false,
      "Every op family and the whole model on the device against the CPU reference (`flow4d selftest`): a dict with "
      "one entry per check and 'passed'. A mismatch is a failed check; no device raises flow4d.Error.");

  m.def(
      "tune",
      [](const std::string& device, const py::handle& input, uint32_t target, const std::string& scale,
         const py::handle& weights, uint32_t frames, const std::string& block, int repeats, const py::handle& out,
         const std::vector<std::string>& variants) {
        const TuneOptions o{device,
                            optional_path_arg(input, "input"),
                            target,
                            scale,
                            optional_path_arg(weights, "weights"),
                            frames,
                            block,
                            repeats,
                            optional_path_arg(out, "out"),
                            variants};
        TuneReport r;
        {
          py::gil_scoped_release release;
          r = tune(o);
        }
        return tune_dict(r);
      },
      py::kw_only(), py::arg("device") = "", py::arg("input") = "", py::arg("target") = 0, py::arg("scale") = "av2",
      py::arg("weights") = "", py::arg("frames") = 5, py::arg("block") = "STDB-P", py::arg("repeats") = 2,
      py::arg("out") = "", py::arg("variants") = std::vector<std::string>{},
      "The conv variants timed on this device, the fastest per conv shape merged into its tuning file (`flow4d "
      "tune`).");
}

void bind_log_commands(py::module_& m) {
  m.def(
      "synthesize_log",
      [](const py::handle& out, int frames, uint32_t seed, const std::string& scale, int beams, int azimuth_steps,
         int eval_every, float eval_radius, bool variety, double pedestrians, bool either_side, bool reversing_ego,
         bool force) {
        const SynthOptions o{frames,      seed,    scale,       beams,       azimuth_steps, eval_every,
                             eval_radius, variety, pedestrians, either_side, reversing_ego, force};
        const std::string path = path_arg(out, "out");
        SynthSummary s;
        {
          py::gil_scoped_release release;
          s = synthesize_log(path, o);
        }
        return py::dict(py::arg("frames") = s.frames, py::arg("points") = s.points);
      },
      py::arg("out"), py::kw_only(), py::arg("frames") = 5, py::arg("seed") = 1, py::arg("scale") = "tiny",
      py::arg("beams") = 0, py::arg("azimuth_steps") = 0, py::arg("eval_every") = 0, py::arg("eval_radius") = 50.0f,
      py::arg("variety") = false, py::arg("pedestrians") = 1.0, py::arg("either_side") = false,
      py::arg("reversing_ego") = false, py::arg("force") = false,
      "A generated LiDAR log with ground-truth flow (`flow4d synth`).");

  m.def(
      "transform_log",
      [](const py::handle& input, const py::handle& out, double yaw_degrees, bool mirror, bool reverse, bool force) {
        const std::string from = path_arg(input, "input"), to = path_arg(out, "out");
        py::gil_scoped_release release;
        return transform_log(from, to, {yaw_degrees, mirror, reverse, force});
      },
      py::arg("input"), py::arg("out"), py::kw_only(), py::arg("yaw_degrees") = 0.0, py::arg("mirror") = false,
      py::arg("reverse") = false, py::arg("force") = false,
      "A log turned about z, mirrored and/or reversed in time, its ground truth still valid (`flow4d transform`); "
      "returns its frame count.");

  m.def(
      "render_frame",
      [](const py::handle& log, const py::handle& png, const py::handle& prediction, const std::string& result,
         const std::string& frame, const py::handle& ply, float range, int pixels, float max_flow, bool force) {
        const std::string log_path = path_arg(log, "log"), png_path = path_arg(png, "png");
        const RenderOptions o{optional_path_arg(prediction, "prediction"),
                              result,
                              frame,
                              optional_path_arg(ply, "ply"),
                              range,
                              pixels,
                              max_flow,
                              force};
        RenderSummary r;
        {
          py::gil_scoped_release release;
          r = render_frame(log_path, png_path, o);
        }
        return py::dict(py::arg("timestamp") = r.timestamp, py::arg("points") = r.points, py::arg("width") = r.width,
                        py::arg("height") = r.height, py::arg("compared") = r.compared);
      },
      py::arg("log"), py::arg("png"), py::kw_only(), py::arg("prediction") = "", py::arg("result") = "",
      py::arg("frame") = "", py::arg("ply") = "", py::arg("range") = 40.0f, py::arg("pixels") = 640,
      py::arg("max_flow") = 1.0f, py::arg("force") = false,
      "A bird's-eye PNG of one frame's flow, ground truth | prediction | error where both exist (`flow4d render`).");

  m.def(
      "write_submission",
      [](const py::handle& logs, const py::handle& predictions, const py::handle& out, const std::string& result,
         int version, bool force, const py::handle& arrow_dir, const py::handle& node) {
        const SubmissionOptions o{path_list_arg(logs, "logs"),
                                  path_arg(predictions, "predictions"),
                                  result,
                                  version,
                                  path_arg(out, "out"),
                                  force,
                                  optional_path_arg(arrow_dir, "arrow_dir"),
                                  optional_path_arg(node, "node")};
        SubmissionSummary s;
        {
          py::gil_scoped_release release;
          s = write_submission(o);
        }
        return py::dict(py::arg("logs") = s.logs, py::arg("sweeps") = s.sweeps, py::arg("rows") = s.rows,
                        py::arg("bytes") = s.bytes);
      },
      py::arg("logs"), py::arg("predictions"), py::arg("out"), py::kw_only(), py::arg("result") = "",
      py::arg("version") = 2, py::arg("force") = false, py::arg("arrow_dir") = "", py::arg("node") = "",
      "An Argoverse 2 Scene Flow Challenge submission zip from predictions (`flow4d submit`).");
}

}  // namespace

void bind_commands(py::module_& m) {
  bind_device_commands(m);
  bind_log_commands(m);
}

}  // namespace flow4d::python
