# One Engine shared by Python threads, and logs whose frames lost their ground masks (issue 43). Before:
# two threads on one Vulkan engine segfaulted in lavapipe's threads, and a frame without ground_mask was
# predicted under the default --ground file as if it had no ground (its flow off by up to 2.5 m), no word.
import ctypes
import ctypes.util
import os
import shutil
import subprocess
import threading

import numpy as np
import pytest

import flow4d

FRAMES = 2  # the shortest window keeps lavapipe runs short; sharing and masks do not depend on it


def window(log, target):
    return [log[max(0, i)] for i in range(target - FRAMES + 2, target + 2)]


def predict(engine, frames):
    return engine.predict(points=[f["points"] for f in frames], poses=[f["pose"] for f in frames],
                          ground=[f["ground"] for f in frames], timestamps=[f["timestamp"] for f in frames])


def model():
    return flow4d.Model.untrained(frames=FRAMES, seed=2)


@pytest.mark.parametrize("backend", ["cpu", "vulkan"])
def test_threads_sharing_one_engine_get_the_single_threaded_flow(backend, scene, request):
    if backend == "vulkan":
        request.getfixturevalue("vulkan_available")
    frames = window(flow4d.OpenSceneFlowLog(scene), 1)
    engine = flow4d.Engine(model(), backend=backend, profile=True)
    want = predict(engine, frames)
    results, errors = [], []

    def work():
        try:
            for _ in range(2):
                results.append(predict(engine, frames))
                engine.profile_table()
        except Exception as e:  # noqa: BLE001 - reported below, with the thread's own message
            errors.append(e)

    threads = [threading.Thread(target=work) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    assert len(results) == 8
    for r in results:
        assert r["flow"].tobytes() == want["flow"].tobytes(), "a shared engine's flow differs from one thread's"
        assert np.array_equal(r["is_dynamic"], want["is_dynamic"])


def hdf5():
    name = ctypes.util.find_library("hdf5_serial") or ctypes.util.find_library("hdf5")
    if not name:
        pytest.skip("no libhdf5 to take a ground mask out of a log with (missing library)")
    lib = ctypes.CDLL(name)
    lib.H5Fopen.argtypes, lib.H5Fopen.restype = [ctypes.c_char_p, ctypes.c_uint, ctypes.c_int64], ctypes.c_int64
    lib.H5Ldelete.argtypes, lib.H5Ldelete.restype = [ctypes.c_int64, ctypes.c_char_p, ctypes.c_int64], ctypes.c_int
    lib.H5Fclose.argtypes, lib.H5Fclose.restype = [ctypes.c_int64], ctypes.c_int
    return lib


def without_masks(log, out, timestamps):
    """A copy of `log` at `out` whose frames `timestamps` have no ground_mask (H5Ldelete, as a broken log)."""
    shutil.copy(log, out)
    lib = hdf5()
    f = lib.H5Fopen(str(out).encode(), 1, 0)  # H5F_ACC_RDWR, H5P_DEFAULT
    assert f >= 0
    for t in timestamps:
        assert lib.H5Ldelete(f, f"{t}/ground_mask".encode(), 0) >= 0
    assert lib.H5Fclose(f) >= 0
    return str(out)


def infer(cli, log, out, *ground):
    return subprocess.run([cli, "infer", "--untrained", "--num-frames", str(FRAMES), "--seed", "2", "--backend", "cpu",
                           "--input", log, "--output", out, "--frames", "0:2", *ground],
                          capture_output=True, text=True)


def test_ground_file_refuses_a_log_frame_without_a_mask(cli, scene, tmp_path):
    ts = flow4d.OpenSceneFlowLog(scene).timestamps
    one = without_masks(scene, tmp_path / "one.h5", [ts[1]])
    bare = without_masks(scene, tmp_path / "bare.h5", ts)
    out = str(tmp_path / "flow.h5")
    for log, frame in ((one, ts[1]), (bare, ts[0])):
        r = infer(cli, log, out)
        assert r.returncode != 0
        assert f"'{log}' frame {frame} has no ground mask" in r.stderr, r.stderr
        assert "pass --ground auto to segment it, or --ground none" in r.stderr, r.stderr
        assert not os.path.exists(out)
        engine = flow4d.Engine(model(), backend="cpu")
        for source in (log, flow4d.OpenSceneFlowLog(log)):
            with pytest.raises(flow4d.Error, match=f"frame {frame} has no ground mask.*ground='auto'"):
                engine.predict_log(source, out)
            assert not os.path.exists(out)
    # auto and none run such logs; none reads no mask, so it gives the intact log's flow.
    for ground in ("auto", "none"):
        r = infer(cli, bare, str(tmp_path / f"{ground}.h5"), "--ground", ground)
        assert r.returncode == 0, r.stderr
        engine = flow4d.Engine(model(), backend="cpu", ground=ground)
        assert engine.predict_log(one, str(tmp_path / f"py_{ground}.h5"), last=2)["frames"] == 2
    assert infer(cli, scene, str(tmp_path / "intact.h5"), "--ground", "none").returncode == 0
    for t in ts[:2]:
        got, _ = flow4d.read_flow(str(tmp_path / "none.h5"), t)
        want, _ = flow4d.read_flow(str(tmp_path / "intact.h5"), t)
        assert got.tobytes() == want.tobytes()


def test_convert_refuses_a_log_frame_without_a_mask_under_ground_file(cli, scene, tmp_path):
    """convert used to write such a frame with an all-zero mask: a log the check above then accepted."""
    ts = flow4d.OpenSceneFlowLog(scene).timestamps
    one = without_masks(scene, tmp_path / "one.h5", [ts[1]])
    out = tmp_path / "converted.h5"
    r = subprocess.run([cli, "convert", "--input", one, "--output", out], capture_output=True, text=True)
    assert r.returncode != 0 and f"frame {ts[1]} has no ground mask" in r.stderr, r.stderr
    assert not out.exists()
    r = subprocess.run([cli, "convert", "--input", one, "--output", out, "--ground", "auto", "--ground-z", "0"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_engine_predict_refuses_log_frames_where_one_lost_its_mask(scene, tmp_path):
    ts = flow4d.OpenSceneFlowLog(scene).timestamps
    frames = window(flow4d.OpenSceneFlowLog(without_masks(scene, tmp_path / "one.h5", [ts[1]])), 1)
    assert frames[0]["ground"] is None and frames[1]["ground"] is not None
    with pytest.raises(flow4d.Error, match=rf"frame 0 \({ts[1]}\) has no ground mask but frame 1 \({ts[2]}\) has one"):
        predict(flow4d.Engine(model(), backend="cpu"), frames)
    assert len(predict(flow4d.Engine(model(), backend="cpu", ground="auto"), frames)["flow"]) == len(frames[0]["points"])


def test_training_refuses_a_log_frame_without_a_mask(scene, tmp_path):
    ts = flow4d.OpenSceneFlowLog(scene).timestamps
    one = without_masks(scene, tmp_path / "one.h5", [ts[2]])
    out = str(tmp_path / "w.safetensors")
    with pytest.raises(flow4d.Error, match=f"frame {ts[2]} has no ground_mask: training takes every frame's"):
        flow4d.train(one, out, frames=FRAMES, steps=1)
    assert not os.path.exists(out)
