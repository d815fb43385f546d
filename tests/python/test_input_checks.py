# Arguments the module refused, or refused with a misleading message (issue-driven): paths as pathlib.Path
# everywhere, bytes named as what they are, a directory given as weights, HDF5's error dump on other threads.
import shutil
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

import flow4d


def test_model_given_a_directory_says_so(tmp_path):
    with pytest.raises(flow4d.Error, match="is a directory, not a weights file") as e:
        flow4d.Model(tmp_path)
    assert "9223372036854775807" not in str(e.value)


def test_train_given_bytes_names_the_type(scene, tmp_path):
    out = str(tmp_path / "w.safetensors")
    with pytest.raises(flow4d.Error, match=r"train must be a path as str or os.PathLike .*got bytes b'"):
        flow4d.train(scene.encode(), out)
    with pytest.raises(flow4d.Error, match=r"val\[0\] must be a path as str or os.PathLike .*got bytes"):
        flow4d.train(scene, out, val=[scene.encode()])
    with pytest.raises(flow4d.Error, match=r"init must be a path \(str or os.PathLike.*got int"):
        flow4d.train(scene, out, init=3)


def test_every_path_argument_takes_a_pathlib_path(scene, tmp_path):
    log = Path(scene)
    engine = flow4d.Engine(flow4d.Model.untrained(frames=2), backend="pose")
    flow = tmp_path / "pose.h5"
    assert engine.predict_log(log, flow, last=2)["frames"] == 2
    assert flow4d.evaluate(flow, log)["frames"] == 2
    assert flow4d.evaluate([flow], [log])["frames"] == 2
    assert flow4d.evaluate_split([flow], [log], json=tmp_path / "m.json")["frames"] == 2
    assert (tmp_path / "m.json").exists()
    timestamps = flow4d.OpenSceneFlowLog(log).timestamps
    flow_0, dynamic_0 = flow4d.read_flow(flow, timestamps[0])
    copy = tmp_path / "copy.h5"
    flow4d.write_flow_file(copy, [(timestamps[0], flow_0, dynamic_0)])
    assert (flow4d.read_flow(copy, timestamps[0])[0] == flow_0).all()


def test_bytes_paths_are_refused_by_name(scene, tmp_path):
    raw = scene.encode()
    engine = flow4d.Engine(flow4d.Model.untrained(frames=2), backend="pose")
    calls = {
        "path": lambda: flow4d.OpenSceneFlowLog(raw),
        "prediction": lambda: flow4d.evaluate(raw, scene),
        "ground_truth": lambda: flow4d.evaluate(scene, raw),
        "input": lambda: engine.predict_log(raw, str(tmp_path / "x.h5")),
        "output": lambda: engine.predict_log(scene, str(tmp_path / "x.h5").encode()),
        "out": lambda: flow4d.synthesize_log(str(tmp_path / "s.h5").encode()),
    }
    for what, call in calls.items():
        with pytest.raises(TypeError, match=f"^{what} must be a path as str or os.PathLike.*got bytes.*os.fsdecode"):
            call()
    with pytest.raises(TypeError, match=r"prediction\[1\] must be a path .*got int"):
        flow4d.evaluate([scene, 3], [scene, scene])


def test_hdf5_prints_no_error_stack_on_python_threads(scene, tmp_path, capfd):
    broken = tmp_path / "broken.h5"
    shutil.copy(scene, broken)
    with open(broken, "r+b") as f:
        f.truncate(broken.stat().st_size // 2)

    def open_log():
        with pytest.raises(flow4d.Error, match="cannot open"):
            flow4d.OpenSceneFlowLog(broken)

    with ThreadPoolExecutor(max_workers=2) as pool:
        for job in [pool.submit(open_log) for _ in range(2)]:
            job.result()
    assert "HDF5-DIAG" not in capfd.readouterr().err
