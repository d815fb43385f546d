// flow4d.OpenSceneFlowLog, flow4d.read_flow and flow4d.evaluate (the file formats and metrics of flow4d::tools).
#include <pybind11/stl.h>

#include <algorithm>
#include <cmath>

#include "arrays.h"
#include "flow4d/error.h"
#include "flow4d/ground.h"
#include "flow4d/metrics.h"
#include "flow4d/opensceneflow.h"
#include "flow4d/sweeps.h"

namespace flow4d::python {

namespace {

py::dict frame_dict(const Frame& f) {
  py::dict d;
  d["timestamp"] = f.timestamp;
  d["points"] = float_array(f.points, 3);
  py::array_t<float> pose({4, 4});
  std::copy(f.pose.begin(), f.pose.end(), pose.mutable_data());
  d["pose"] = pose;
  d["ground"] = f.ground.empty() ? py::object(py::none()) : py::object(bool_array(f.ground));
  return d;
}

py::dict truth_dict(const GroundTruth& t) {
  py::dict d;
  d["flow"] = float_array(t.flow, 3);
  d["flow_is_valid"] = bool_array(t.flow_is_valid);
  d["flow_category_indices"] = uint8_array(t.flow_category_indices);
  d["eval_mask"] = bool_array(t.eval_mask);
  py::array_t<int32_t> inst(py::ssize_t(t.instance.size()));
  std::copy(t.instance.begin(), t.instance.end(), inst.mutable_data());
  d["instance"] = inst;
  return d;
}

py::dict three_way_dict(const ThreeWayEpe& t) {
  return py::dict(py::arg("EPE_FD") = t.foreground_dynamic, py::arg("EPE_BS") = t.background_static,
                  py::arg("EPE_FS") = t.foreground_static, py::arg("three_way") = t.three_way,
                  py::arg("dynamic_iou") = t.dynamic_iou);
}

py::dict metrics_dict(const MetricsReport& r) {
  py::dict d, buckets;
  d["frames"] = r.frames;
  d["frame_mean"] = three_way_dict(r.frame_mean);
  d["count_weighted"] = three_way_dict(r.count_weighted);
  for (size_t c = 0; c < r.classes.size(); ++c)
    buckets[py::str(r.classes[c])] =
        py::dict(py::arg("static") = r.static_epe[c], py::arg("dynamic") = r.dynamic_epe[c]);
  d["bucketed"] = buckets;
  d["bucketed_mean_static"] = r.mean_static;
  d["bucketed_mean_dynamic"] = r.mean_dynamic;
  d["table"] = r.table;
  return d;
}

// The arrays of one frame to score, checked, kept alive while the metrics read them.
struct EvalArrays {
  py::array_t<float> points, flow, gt_flow, pose_flow;
  py::array_t<uint8_t> valid, category, mask;
  EvalFrame frame() const {
    return {{points.data(), size_t(points.size())},   {flow.data(), size_t(flow.size())},
            {gt_flow.data(), size_t(gt_flow.size())}, {pose_flow.data(), size_t(pose_flow.size())},
            {valid.data(), size_t(valid.size())},     {category.data(), size_t(category.size())},
            {mask.data(), size_t(mask.size())}};
  }
};

EvalArrays eval_arrays(const py::handle& obj, size_t index) {
  if (!py::isinstance<py::dict>(obj)) throw py::type_error("frames[" + std::to_string(index) + "] must be a dict");
  const auto d = py::reinterpret_borrow<py::dict>(obj);
  const std::string at = "frames[" + std::to_string(index) + "]";
  auto get = [&](const char* key) -> py::handle {
    if (!d.contains(key)) throw py::value_error(at + " has no '" + key + "'");
    return d[key];
  };
  EvalArrays a;
  a.points = points_array(get("points"), at + "['points']");
  const size_t n = size_t(a.points.shape(0));
  auto rows = [&](const char* key, bool allow_nonfinite) {
    py::array_t<float> v = points_array(get(key), at + "['" + key + "']", allow_nonfinite);
    if (size_t(v.shape(0)) != n)
      throw py::value_error(at + "['" + key + "'] has " + std::to_string(v.shape(0)) + " rows, points " +
                            std::to_string(n));
    return v;
  };
  a.flow = rows("flow", false);  // a NaN prediction is refused, not scored as perfect
  a.gt_flow = rows("gt_flow", true);
  a.pose_flow = rows("pose_flow", false);
  a.valid = mask_array(get("flow_is_valid"), n, at + "['flow_is_valid']");
  a.category = mask_array(get("flow_category_indices"), n, at + "['flow_category_indices']");
  if (d.contains("mask") && !d["mask"].is_none())
    a.mask = mask_array(d["mask"], n, at + "['mask']");
  else
    a.mask = py::array_t<uint8_t>(0);
  return a;
}

// segment_ground's keywords as GroundParams. Only the types are checked here; the values are the
// library's to judge (flow4d::check_ground_params), so Python and C++ callers get the same message.
GroundParams ground_params(const py::kwargs& kw) {
  static const std::pair<const char*, float GroundParams::*> lengths[] = {
      {"bin_size", &GroundParams::bin_size},      {"max_range", &GroundParams::max_range},
      {"ground_z", &GroundParams::ground_z},      {"max_start_offset", &GroundParams::max_start_offset},
      {"max_slope", &GroundParams::max_slope},    {"max_fit_error", &GroundParams::max_fit_error},
      {"max_step", &GroundParams::max_step},      {"max_gap", &GroundParams::max_gap},
      {"threshold", &GroundParams::threshold},    {"refine_cell", &GroundParams::refine_cell},
      {"refine_band", &GroundParams::refine_band}};
  GroundParams g;
  for (const auto& [key, value] : kw) {
    const std::string k = py::str(key);
    if (k == "segments") {
      int64_t n = 0;
      try {
        n = value.cast<int64_t>();
      } catch (const py::cast_error&) {
        throw py::type_error("segment_ground(): segments must be an integer, got " + std::string(py::repr(value)));
      }
      // Out of uint32 it cannot reach the library's check: the same words for it.
      if (n < 0 || n > int64_t(UINT32_MAX))
        throw Error("ground segmentation: segments " + std::to_string(n) +
                    " must be 3 .. 4096 (angular segments; default 360)");
      g.segments = uint32_t(n);
      continue;
    }
    const auto* field =
        std::find_if(std::begin(lengths), std::end(lengths), [&](const auto& f) { return k == f.first; });
    if (field == std::end(lengths)) throw py::type_error("segment_ground() got an unknown parameter '" + k + "'");
    try {
      g.*(field->second) = value.cast<float>();
    } catch (const py::cast_error&) {
      throw py::type_error("segment_ground(): " + k + " must be a number, got " + std::string(py::repr(value)));
    }
  }
  return g;
}

// source[i] for any FrameSource, negative indices from the end, read without the GIL.
template <class Source>
py::dict frame_at(Source& source, py::ssize_t i) {
  if (i < 0) i += py::ssize_t(source.size());
  if (i < 0 || size_t(i) >= source.size()) throw py::index_error("frame index out of range");
  Frame f;
  {
    py::gil_scoped_release release;
    f = source.read(size_t(i));
  }
  return frame_dict(f);
}

}  // namespace

void bind_tools(py::module_& m) {
  py::class_<OpenSceneFlowLog>(m, "OpenSceneFlowLog", "An OpenSceneFlow / DeFlow .h5 log, one frame per timestamp.")
      .def(py::init([](const py::handle& path) { return std::make_unique<OpenSceneFlowLog>(path_arg(path, "path")); }),
           py::arg("path"))
      .def("__len__", &OpenSceneFlowLog::size)
      .def_property_readonly("timestamps",
                             [](const OpenSceneFlowLog& log) {
                               std::vector<std::string> t;
                               for (size_t i = 0; i < log.size(); ++i) t.push_back(log.timestamp(i));
                               return t;
                             })
      .def("__getitem__", &frame_at<OpenSceneFlowLog>)
      .def(
          "truth",
          [](const OpenSceneFlowLog& log, size_t i) {
            if (i >= log.size()) throw py::index_error("frame index out of range");
            return truth_dict(log.read_truth(i));
          },
          py::arg("index"), "Ground truth of frame `index` (empty arrays where the log has none).");

  py::class_<SweepDirectory>(
      m, "SweepDirectory",
      "A directory of .bin/.pcd/.ply sweeps with a KITTI or TUM trajectory, read like OpenSceneFlowLog.")
      .def(py::init([](const py::handle& dir, const py::handle& poses, const std::string& pose_format,
                       const py::handle& calib, const std::string& match, double tolerance, const py::object& extrinsic,
                       const std::string& ground) {
             SweepOptions o;
             o.poses = path_arg(poses, "poses");
             o.pose_format = pose_format_from_string(pose_format);
             o.calib = optional_path_arg(calib, "calib");
             if (match != "order" && match != "timestamp")
               throw py::value_error("match must be 'order' or 'timestamp'");
             o.match = match == "timestamp" ? PoseMatch::ByTimestamp : PoseMatch::ByOrder;
             o.match_tolerance_s = tolerance;
             if (!extrinsic.is_none()) o.extrinsic = pose_array(extrinsic, "extrinsic");
             if (ground != "file" && ground != "none") throw py::value_error("ground must be 'file' or 'none'");
             o.ground = ground == "none" ? GroundSource::None : GroundSource::File;
             return std::make_unique<SweepDirectory>(path_arg(dir, "dir"), o);
           }),
           py::arg("dir"), py::kw_only(), py::arg("poses"), py::arg("pose_format") = "kitti", py::arg("calib") = "",
           py::arg("match") = "order", py::arg("match_tolerance") = 0.02, py::arg("extrinsic") = py::none(),
           py::arg("ground") = "file")
      .def("__len__", &SweepDirectory::size)
      .def_property_readonly("timestamps",
                             [](const SweepDirectory& d) {
                               std::vector<std::string> t;
                               for (size_t i = 0; i < d.size(); ++i) t.push_back(d.timestamp(i));
                               return t;
                             })
      .def("file", &SweepDirectory::file, py::arg("index"))
      .def("__getitem__", &frame_at<SweepDirectory>);

  m.def(
      "segment_ground",
      [](const py::handle& points, const py::kwargs& kw) {
        const py::array_t<float> p = points_array(points, "points");
        const GroundParams g = ground_params(kw);
        std::vector<uint8_t> mask;
        {
          py::gil_scoped_release release;
          mask = segment_ground({p.data(), size_t(p.size())}, g);  // the library checks g (flow4d.Error)
        }
        return bool_array(mask);
      },
      py::arg("points"),
      "The ground mask of one sweep (line fits in polar bins); parameters as keywords (see flow4d/ground.h).");

  m.def(
      "read_sweep", [](const py::handle& path) { return frame_dict(read_sweep_file(path_arg(path, "path"))); },
      py::arg("path"), "One .bin/.pcd/.ply sweep: points (N, 3) float32 and its ground field, if any.");

  m.def(
      "read_flow",
      [](const py::handle& path, const std::string& timestamp, const std::string& result) {
        const FlowFrame f = read_flow_frame(path_arg(path, "path"), timestamp, result);
        return py::make_tuple(float_array(f.flow, 3), bool_array(f.is_dynamic));
      },
      py::arg("path"), py::arg("timestamp"), py::arg("result") = "",
      "(flow, is_dynamic) of one frame of a flow file; with `result`, the flow of a log's in-log result of that name "
      "(is_dynamic then empty).");

  m.def(
      "write_flow_file",
      [](const py::handle& path, const py::list& frames, bool force) {
        FlowFileSink sink(path_arg(path, "path"), force);
        for (const py::handle& item : frames) {
          const py::tuple t = py::reinterpret_borrow<py::tuple>(item);
          if (t.size() != 3)
            throw py::type_error("write_flow_file: frames are (timestamp, flow (N, 3), is_dynamic (N,)) tuples");
          Prediction p;
          p.timestamp = t[0].cast<std::string>();
          const py::array_t<float> flow = points_array(t[1], "flow", true);
          p.flow.assign(flow.data(), flow.data() + flow.size());
          const py::array_t<uint8_t, py::array::c_style | py::array::forcecast> dyn(t[2]);
          if (size_t(dyn.size()) * 3 != p.flow.size())
            throw py::value_error("write_flow_file: is_dynamic needs one value per flow row");
          p.is_dynamic.assign(dyn.data(), dyn.data() + dyn.size());
          sink.write(p);
        }
        sink.commit();
      },
      py::arg("path"), py::arg("frames"), py::arg("force") = false,
      "A flow file (as `flow4d infer` writes) from (timestamp, flow, is_dynamic) tuples; an existing file only with "
      "force.");

  m.def(
      "evaluate",
      [](const py::handle& prediction, const py::handle& ground_truth) {
        // One binding, not an overload per form: an overload set would refuse a pathlib.Path with pybind11's
        // list of signatures instead of path_arg's message.
        MetricsReport r;
        if (is_path(prediction) || py::isinstance<py::bytes>(prediction)) {
          const std::string p = path_arg(prediction, "prediction"), g = path_arg(ground_truth, "ground_truth");
          py::gil_scoped_release release;
          r = evaluate_flow_file(p, g);
        } else {
          const auto p = path_list_arg(prediction, "prediction"), g = path_list_arg(ground_truth, "ground_truth");
          py::gil_scoped_release release;
          r = evaluate_flow_files(p, g);
        }
        return metrics_dict(r);
      },
      py::arg("prediction"), py::arg("ground_truth"),
      "The AV2 metrics of a flow file against a log's ground truth (paths: str or os.PathLike); given lists of flow "
      "files and their logs, a split: paired in order, scored as one (frame means over all frames).");

  m.def(
      "evaluate_split",
      [](const py::handle& predictions, const py::handle& ground_truths, const std::string& result,
         const py::handle& json, bool force) {
        SplitEvalOptions o;
        o.predictions = path_list_arg(predictions, "predictions");
        o.ground_truths = path_list_arg(ground_truths, "ground_truths");
        o.result = result;
        o.json = optional_path_arg(json, "json");
        o.force = force;
        MetricsReport r;
        {
          py::gil_scoped_release release;
          r = evaluate_split(o);
        }
        py::dict d = metrics_dict(r);
        d["logs"] = r.logs;
        d["directions"] = r.directions;
        return d;
      },
      py::arg("predictions"), py::arg("ground_truths"), py::kw_only(), py::arg("result") = "", py::arg("json") = "",
      py::arg("force") = false,
      "A split scored as one, as `flow4d eval` does: one prediction per log, or the --out-dir of infer --dataset and "
      "the directory of logs it read; json: also write the metrics there.");

  m.def(
      "evaluate_frames",
      [](const py::list& frames) {
        std::vector<EvalArrays> arrays;
        for (size_t i = 0; i < frames.size(); ++i) arrays.push_back(eval_arrays(frames[i], i));
        std::vector<EvalFrame> views;
        for (const auto& a : arrays) views.push_back(a.frame());
        MetricsReport r;
        {
          py::gil_scoped_release release;
          r = evaluate_frames(views);
        }
        return metrics_dict(r);
      },
      py::arg("frames"),
      "The AV2 metrics over frames in memory: each a dict of points, flow, gt_flow, pose_flow (N, 3) float32, "
      "flow_is_valid, flow_category_indices (N,) and optionally mask (N,) of the points to score.");

  m.def(
      "pose_flow",
      [](const py::handle& points, const py::handle& pose, const py::handle& next_pose) {
        const py::array_t<float> p = points_array(points, "points");
        const auto a = pose_array(pose, "pose"), b = pose_array(next_pose, "next_pose");
        return flow_array(flow4d::pose_flow({p.data(), size_t(p.size())}, a, b));
      },
      py::arg("points"), py::arg("pose"), py::arg("next_pose"), "Ego-motion flow T p - p of every point.");
}

}  // namespace flow4d::python
