# The Python module against the flow4d command: the same log gives bitwise the same flow, bad input raises.
import subprocess
import threading
import time

import numpy as np
import pytest

import flow4d

FRAMES = 3  # a 3-frame model keeps lavapipe runs short; the window logic is the same as for 5


def window(log, target, frames=FRAMES):
    """The frames feeding `target`: history clamped to the first frame, then the next frame."""
    return [log[max(0, i)] for i in range(target - frames + 2, target + 2)]


def write_kitti_sweeps(log, parent, name):
    """The log as a KITTI-style drive: NAME/000000.bin ... (x y z intensity) and parent/poses.txt (3x4 rows)."""
    import struct

    sweeps = parent / name
    sweeps.mkdir()
    with open(parent / "poses.txt", "w") as poses:
        for i in range(len(log)):
            f = log[i]
            with open(sweeps / f"{i:06d}.bin", "wb") as out:
                out.write(b"".join(struct.pack("<4f", *p, 0.0) for p in f["points"]))
            poses.write(" ".join(repr(float(v)) for v in f["pose"][:3].reshape(-1)) + "\n")
    return sweeps


def log_timestamps(path):
    return flow4d.OpenSceneFlowLog(path).timestamps


def predict(engine, frames):
    return engine.predict(points=[f["points"] for f in frames], poses=[f["pose"] for f in frames],
                          ground=[f["ground"] for f in frames], timestamps=[f["timestamp"] for f in frames])


def cli_flow(cli, scene, out, backend, precision="fp32"):
    subprocess.run([cli, "infer", "--untrained", "--num-frames", str(FRAMES), "--seed", "1", "--backend", backend,
                    "--precision", precision, "--input", scene, "--output", out, "--frames", "0:2"],
                   check=True, capture_output=True)
    return out


def test_module_basics():
    assert flow4d.__version__.count(".") == 2
    info = flow4d.Model.untrained(frames=FRAMES).info
    assert info["frames"] == FRAMES and info["grid"][3] == FRAMES and info["convs"] > 0
    assert info["parameters"] > 4_000_000 and info["untrained"]


def test_backends_are_the_librarys():
    assert flow4d.backends() == ["vulkan", "cpu", "pose"]
    assert "CPU executor" in flow4d.Engine(flow4d.Model.untrained(frames=FRAMES), backend="cpu").device
    with pytest.raises(flow4d.Error, match="vulkan, cpu or pose"):
        flow4d.Engine(flow4d.Model.untrained(frames=FRAMES), backend="cuda")


@pytest.mark.parametrize("backend", ["cpu", "vulkan"])
def test_predict_equals_cli_bitwise(backend, cli, scene, tmp_path, request):
    if backend == "vulkan":
        request.getfixturevalue("vulkan_available")
    out = cli_flow(cli, scene, str(tmp_path / "cli.h5"), backend)
    log = flow4d.OpenSceneFlowLog(scene)
    engine = flow4d.Engine(flow4d.Model.untrained(frames=FRAMES, seed=1), backend=backend)
    for target in (0, 1):  # target 0 has its history clamped to frame 0
        got = predict(engine, window(log, target))
        flow, dynamic = flow4d.read_flow(out, log.timestamps[target])
        assert got["timestamp"] == log.timestamps[target]
        assert got["flow"].dtype == np.float32 and got["flow"].shape == (len(log[target]["points"]), 3)
        assert np.array_equal(got["flow"], flow), f"target {target}: Python and CLI flow differ"
        assert np.array_equal(got["is_dynamic"], dynamic)


def test_float16_storage_equals_cli_bitwise(cli, scene, tmp_path, vulkan_available):
    out = cli_flow(cli, scene, str(tmp_path / "cli16.h5"), "vulkan", "fp16")
    log = flow4d.OpenSceneFlowLog(scene)
    model = flow4d.Model.untrained(frames=FRAMES, seed=1)
    half = flow4d.Engine(model, precision="fp16")
    full = flow4d.Engine(model, precision="fp32")
    got = predict(half, window(log, 1))
    flow, _ = flow4d.read_flow(out, log.timestamps[1])
    assert np.array_equal(got["flow"], flow), "Python and CLI float16 flow differ"
    reference = predict(full, window(log, 1))["flow"]
    assert 0 < np.abs(got["flow"] - reference).max() < 1e-3, "float16 storage rounds, by under a millimetre here"
    with pytest.raises(flow4d.Error, match="unknown precision 'fp64'"):
        flow4d.Engine(model, precision="fp64")
    with pytest.raises(flow4d.Error, match="is a Vulkan path"):
        flow4d.Engine(model, backend="cpu", precision="fp16")


def test_predict_log_equals_cli(cli, scene, tmp_path):
    out = cli_flow(cli, scene, str(tmp_path / "cli.h5"), "cpu")
    engine = flow4d.Engine(flow4d.Model.untrained(frames=FRAMES, seed=1), backend="cpu")
    mine = str(tmp_path / "py.h5")
    seen = []
    summary = engine.predict_log(scene, mine, first=0, last=2, progress=lambda d, t, ts: seen.append((d, t, ts)))
    assert summary["frames"] == 2
    assert seen == [(1, 2, log_timestamps(scene)[0]), (2, 2, log_timestamps(scene)[1])]
    for ts in flow4d.OpenSceneFlowLog(scene).timestamps[:2]:
        assert np.array_equal(flow4d.read_flow(mine, ts)[0], flow4d.read_flow(out, ts)[0])
    with pytest.raises(flow4d.Error, match="exists"):
        engine.predict_log(scene, mine, first=0, last=1)  # an existing output is kept without force
    m = flow4d.evaluate(mine, scene)
    assert m["frames"] == 2 and np.isfinite(m["frame_mean"]["three_way"])


def test_callers_arrays_are_not_modified(scene):
    frames = window(flow4d.OpenSceneFlowLog(scene), 1)
    before = [(f["points"].copy(), f["pose"].copy(), f["ground"].copy()) for f in frames]
    predict(flow4d.Engine(flow4d.Model.untrained(frames=FRAMES), backend="cpu"), frames)
    for f, (p, q, g) in zip(frames, before):
        assert np.array_equal(f["points"], p) and np.array_equal(f["pose"], q) and np.array_equal(f["ground"], g)


def test_gil_is_released_while_predicting(scene):
    frames = window(flow4d.OpenSceneFlowLog(scene), 1)
    engine = flow4d.Engine(flow4d.Model.untrained(frames=FRAMES), backend="cpu")
    done = threading.Event()
    worker = threading.Thread(target=lambda: ([predict(engine, frames) for _ in range(3)], done.set()))
    ticks = 0
    start = time.monotonic()
    worker.start()
    while not done.is_set():
        ticks += 1
        time.sleep(0.001)
    worker.join()
    elapsed = time.monotonic() - start
    # A predict that held the GIL would stop this loop for its whole duration.
    assert elapsed > 0.05, "the work is too short to tell"
    assert ticks > 0.2 * elapsed / 0.001, f"{ticks} ticks in {elapsed:.2f} s"


def test_bad_input_raises_clearly(scene, tmp_path):
    frames = window(flow4d.OpenSceneFlowLog(scene), 1)
    engine = flow4d.Engine(flow4d.Model.untrained(frames=FRAMES), backend="cpu")
    pts = [f["points"] for f in frames]
    poses = [f["pose"] for f in frames]

    def with_points(i, a):
        p = list(pts)
        p[i] = a
        return p

    with pytest.raises(TypeError, match=r"points\[0\] must be float32, got float64"):
        engine.predict(points=with_points(0, pts[0].astype(np.float64)), poses=poses)
    with pytest.raises(ValueError, match=r"points\[1\] must have shape \(N, 3\)"):
        engine.predict(points=with_points(1, pts[1][:, :2].copy()), poses=poses)
    nan = pts[2].copy()
    nan[5, 1] = np.nan
    with pytest.raises(ValueError, match=r"points\[2\] has a non-finite value at point 5"):
        engine.predict(points=with_points(2, nan), poses=poses)
    with pytest.raises(ValueError, match=r"poses\[0\] must have shape \(4, 4\)"):
        engine.predict(points=pts, poses=[np.eye(3)] + poses[1:])
    with pytest.raises(ValueError, match="non-finite"):
        engine.predict(points=pts, poses=[np.full((4, 4), np.inf)] + poses[1:])
    with pytest.raises(ValueError, match=r"ground\[0\] must have shape"):
        engine.predict(points=pts, poses=poses, ground=[np.zeros(3, bool), None, None])
    with pytest.raises(TypeError, match="numpy array"):
        engine.predict(points=[pts[0].tolist()] + pts[1:], poses=poses)
    with pytest.raises(TypeError, match="list with one array per frame"):
        engine.predict(points=pts[0], poses=poses)
    with pytest.raises(flow4d.Error, match=f"windows of {FRAMES} frames, got 2"):
        engine.predict(points=pts[:2], poses=poses[:2])
    with pytest.raises(flow4d.Error, match="unknown backend"):
        flow4d.Engine(flow4d.Model.untrained(), backend="cuda")
    with pytest.raises(flow4d.Error, match="cannot open weights file"):
        flow4d.Model(str(tmp_path / "missing.safetensors"))
    garbage = tmp_path / "garbage.safetensors"
    garbage.write_bytes(b"\x10\x00\x00\x00\x00\x00\x00\x00not json at all!")
    with pytest.raises(flow4d.Error, match="garbage.safetensors"):
        flow4d.Model(str(garbage))
    with pytest.raises(flow4d.Error):
        flow4d.OpenSceneFlowLog(str(tmp_path / "missing.h5"))


def test_evaluate_frames_equals_evaluate_on_files(cli, scene, tmp_path):
    out = cli_flow(cli, scene, str(tmp_path / "cli.h5"), "cpu")
    log = flow4d.OpenSceneFlowLog(scene)
    frames = []
    for i in range(2):
        f, nxt, truth = log[i], log[i + 1], log.truth(i)
        mask = ~f["ground"] & (truth["eval_mask"] if len(truth["eval_mask"]) else True)
        frames.append(dict(points=f["points"], flow=flow4d.read_flow(out, f["timestamp"])[0], gt_flow=truth["flow"],
                           pose_flow=flow4d.pose_flow(f["points"], f["pose"], nxt["pose"]),
                           flow_is_valid=truth["flow_is_valid"], flow_category_indices=truth["flow_category_indices"],
                           mask=mask))
    mine, theirs = flow4d.evaluate_frames(frames), flow4d.evaluate(out, scene)
    assert mine["frames"] == theirs["frames"] == 2
    assert mine["frame_mean"] == theirs["frame_mean"] and mine["count_weighted"] == theirs["count_weighted"]
    twice = flow4d.evaluate([out, out], [scene, scene])  # a split of the same log twice: the same means
    assert twice["frames"] == 4 and twice["frame_mean"]["three_way"] == pytest.approx(theirs["frame_mean"]["three_way"])
    with pytest.raises(flow4d.Error, match="one prediction per log"):
        flow4d.evaluate([out], [scene, scene])
    bad = dict(frames[0])
    bad["flow"] = bad["flow"].copy()
    bad["flow"][0, 0] = np.nan
    with pytest.raises(ValueError, match=r"frames\[0\]\['flow'\] has a non-finite value"):
        flow4d.evaluate_frames([bad])
    with pytest.raises(ValueError, match="has 3 rows"):
        flow4d.evaluate_frames([dict(frames[0], gt_flow=frames[0]["gt_flow"][:3].copy())])


def test_sweep_directory_reads_like_the_log(tmp_path, scene):
    import os

    log = flow4d.OpenSceneFlowLog(scene)
    sweeps = write_kitti_sweeps(log, tmp_path, "sweeps")
    d = flow4d.SweepDirectory(str(sweeps), poses=str(tmp_path / "poses.txt"), ground="none")
    assert len(d) == len(log) and d.timestamps[0] == "000000"
    for i in range(len(log)):
        assert np.array_equal(d[i]["points"], log[i]["points"])
        assert np.array_equal(d[i]["pose"], log[i]["pose"])
        assert d[i]["ground"] is None
    assert np.array_equal(flow4d.read_sweep(d.file(1))["points"], log[1]["points"])
    engine = flow4d.Engine(flow4d.Model.untrained(frames=FRAMES), backend="cpu")
    with pytest.raises(flow4d.Error, match="has no ground mask"):  # the engine's default takes the input's masks
        engine.predict_log(d, str(tmp_path / "d.h5"))
    engine = flow4d.Engine(flow4d.Model.untrained(frames=FRAMES), backend="cpu", ground="none")
    assert engine.predict_log(d, str(tmp_path / "d.h5"))["frames"] == len(log) - 1
    with pytest.raises(TypeError, match="input must be"):
        engine.predict_log(3, str(tmp_path / "e.h5"))
    with pytest.raises(flow4d.Error, match="has no 'ground' field"):
        flow4d.SweepDirectory(str(sweeps), poses=str(tmp_path / "poses.txt"))[0]
    with pytest.raises(ValueError, match="match must be"):
        flow4d.SweepDirectory(str(sweeps), poses=str(tmp_path / "poses.txt"), match="nearest")
    os.remove(sweeps / "000000.bin")
    with pytest.raises(flow4d.Error, match="poses for"):
        flow4d.SweepDirectory(str(sweeps), poses=str(tmp_path / "poses.txt"), ground="none")


def test_ground_segmentation(scene):
    f = flow4d.OpenSceneFlowLog(scene)[1]
    mask = flow4d.segment_ground(f["points"], ground_z=0)  # generated logs: the ground is z = 0
    assert mask.dtype == np.bool_ and mask.shape == (len(f["points"]),)
    iou = (mask & f["ground"]).sum() / (mask | f["ground"]).sum()
    assert iou > 0.9, iou
    with pytest.raises(TypeError, match="unknown parameter"):
        flow4d.segment_ground(f["points"], height=1)
    frames = window(flow4d.OpenSceneFlowLog(scene), 1)
    engine = flow4d.Engine(flow4d.Model.untrained(frames=FRAMES), backend="cpu", ground="auto", ground_z=0)
    r = predict(engine, frames)
    assert np.array_equal(r["ground"], mask)


def test_sweep_directory_outputs_npy_and_converts(cli, scene, tmp_path):
    import os

    log = flow4d.OpenSceneFlowLog(scene)
    sweeps = write_kitti_sweeps(log, tmp_path, "drive")
    common = [cli, "infer", "--untrained", "--num-frames", str(FRAMES), "--backend", "cpu", "--input", str(sweeps),
              "--poses", str(tmp_path / "poses.txt"), "--ground", "auto", "--ground-z", "0"]
    subprocess.run(common, check=True, capture_output=True)
    out = tmp_path / "drive_flow4d"  # beside the input, never in it
    assert sorted(os.listdir(sweeps)) == [f"{i:06d}.bin" for i in range(len(log))]
    files = sorted(os.listdir(out))
    assert files == sorted([f"{i:06d}_{k}.npy" for i in range(len(log) - 1) for k in ("flow", "dynamic")])
    flow, dyn = np.load(out / "000001_flow.npy"), np.load(out / "000001_dynamic.npy")
    assert flow.dtype == np.float32 and flow.shape == (len(log[1]["points"]), 3) and dyn.dtype == np.bool_
    again = subprocess.run(common, capture_output=True, text=True)
    assert again.returncode == 1 and "exists" in again.stderr

    # convert: the same frames as an .h5 log with the computed ground mask; infer on it gives the same flow.
    converted = str(tmp_path / "converted.h5")
    subprocess.run([cli, "convert", "--input", str(sweeps), "--poses", str(tmp_path / "poses.txt"), "--ground", "auto",
                    "--ground-z", "0", "--output", converted], check=True, capture_output=True)
    c = flow4d.OpenSceneFlowLog(converted)
    assert np.array_equal(c[1]["ground"], flow4d.segment_ground(log[1]["points"], ground_z=0))
    subprocess.run([cli, "infer", "--untrained", "--num-frames", str(FRAMES), "--backend", "cpu", "--input", converted,
                    "--output", str(tmp_path / "c_flow.h5")], check=True, capture_output=True)
    assert np.array_equal(flow4d.read_flow(str(tmp_path / "c_flow.h5"), "000001")[0], flow)
