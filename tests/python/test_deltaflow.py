# DeltaFlow from Python: the model names itself, and both backends give the CLI's flow bitwise.
import subprocess

import numpy as np
import pytest

import flow4d

FRAMES = 3


def test_untrained_deltaflow_describes_itself():
    info = flow4d.Model.untrained_deltaflow(frames=FRAMES, seed=2).info
    assert info["model"] == "deltaflow"
    assert info["description"].startswith("DeltaFlow model (num_layer [2,2,2,2,2,2,2,2,2], decay 0.4")
    assert info["parameters"] == 19938339
    assert info["block"] == ""
    assert flow4d.Model.untrained(frames=FRAMES).info["model"] == "flow4d"


@pytest.mark.parametrize("backend", ["cpu", "vulkan"])
def test_deltaflow_predict_equals_cli_bitwise(backend, cli, scene, tmp_path, request):
    if backend == "vulkan":
        request.getfixturevalue("vulkan_available")
    out = str(tmp_path / "cli.h5")
    subprocess.run([cli, "infer", "--untrained", "--model", "deltaflow", "--num-frames", str(FRAMES), "--seed", "2",
                    "--backend", backend, "--input", scene, "--output", out], check=True, capture_output=True)
    log = flow4d.OpenSceneFlowLog(scene)
    engine = flow4d.Engine(flow4d.Model.untrained_deltaflow(frames=FRAMES, seed=2), backend=backend)
    target = 1
    frames = [log[max(0, i)] for i in range(target - FRAMES + 2, target + 2)]
    got = engine.predict(points=[f["points"] for f in frames], poses=[f["pose"] for f in frames],
                         ground=[f["ground"] for f in frames], timestamps=[f["timestamp"] for f in frames])
    flow, _ = flow4d.read_flow(out, log.timestamps[target])
    assert np.array_equal(got["flow"], flow)
    assert np.abs(got["flow"]).max() > 0


def test_deltaflow_options_are_for_untrained_weights_only(cli, scene, tmp_path):
    r = subprocess.run([cli, "infer", "--untrained", "--model", "pointpillars", "--input", scene, "--output",
                        str(tmp_path / "x.h5")], capture_output=True, text=True)
    assert r.returncode != 0 and "--model 'pointpillars' is unknown" in r.stderr
    r = subprocess.run([cli, "infer", "--untrained", "--model", "deltaflow", "--block", "Conv4D", "--input", scene,
                        "--output", str(tmp_path / "y.h5")], capture_output=True, text=True)
    assert r.returncode != 0 and "DeltaFlow has none" in r.stderr
