# The commands' public calls from Python (selftest, tune, synthesize_log, transform_log, render_frame,
# evaluate_split, write_submission): each gives what its command gives, and refuses what it refuses.
import json
import os
import shutil
import subprocess
import zipfile

import pytest

import flow4d

ARROW = os.path.join(os.path.dirname(__file__), "..", "..", "tools", "arrow")


def test_synthesize_log_equals_the_command(cli, tmp_path):
    made = flow4d.synthesize_log(tmp_path / "py.h5", frames=3, seed=5, eval_every=1, eval_radius=20.0)
    subprocess.run([cli, "synth", "--out", str(tmp_path / "cli.h5"), "--frames", "3", "--seed", "5", "--eval-every", "1",
                    "--eval-radius", "20"], check=True, capture_output=True)
    assert made["frames"] == 3 and made["points"] > 0
    py_log, cli_log = flow4d.OpenSceneFlowLog(str(tmp_path / "py.h5")), flow4d.OpenSceneFlowLog(str(tmp_path / "cli.h5"))
    assert py_log.timestamps == cli_log.timestamps
    assert (py_log[1]["points"] == cli_log[1]["points"]).all()
    assert sum(len(py_log[i]["points"]) for i in range(3)) == made["points"]
    with pytest.raises(flow4d.Error, match="exists"):
        flow4d.synthesize_log(tmp_path / "py.h5", frames=3)
    with pytest.raises(flow4d.Error, match="needs --variety"):
        flow4d.synthesize_log(tmp_path / "other.h5", either_side=True)
    assert not (tmp_path / "other.h5").exists()


def test_transform_log_mirrors_points_and_flow(scene, tmp_path):
    out = tmp_path / "mirrored.h5"
    assert flow4d.transform_log(scene, out, mirror=True) == 4
    before, after = flow4d.OpenSceneFlowLog(scene), flow4d.OpenSceneFlowLog(str(out))
    a, b = before[0]["points"], after[0]["points"]
    assert a.shape == b.shape
    assert (b[:, 1] == -a[:, 1]).all() and (b[:, 0] == a[:, 0]).all()
    assert (after.truth(0)["flow"][:, 1] == -before.truth(0)["flow"][:, 1]).all()
    with pytest.raises(flow4d.Error, match="nothing to do"):
        flow4d.transform_log(scene, tmp_path / "same.h5")
    with pytest.raises(flow4d.Error, match="is the input"):
        flow4d.transform_log(scene, scene, mirror=True, force=True)


def test_render_frame_draws_truth_and_prediction(cli, scene, tmp_path):
    truth = flow4d.render_frame(scene, tmp_path / "truth.png", frame="1", pixels=200)
    assert truth["width"] == 200 and truth["height"] == 200 and not truth["compared"]
    assert (tmp_path / "truth.png").stat().st_size > 0
    pred = str(tmp_path / "pred.h5")
    subprocess.run([cli, "infer", "--input", scene, "--output", pred, "--untrained", "--num-frames", "2", "--backend", "cpu"],
                   check=True, capture_output=True)
    both = flow4d.render_frame(scene, tmp_path / "both.png", prediction=pred, frame="1", pixels=200, ply=str(tmp_path / "p.ply"))
    assert both["compared"] and both["width"] > 3 * 190 and both["timestamp"] == truth["timestamp"]  # three panels
    assert (tmp_path / "p.ply").exists()
    with pytest.raises(flow4d.Error, match="no next frame"):
        flow4d.render_frame(scene, tmp_path / "last.png", frame="3")
    with pytest.raises(flow4d.Error, match="exists"):
        flow4d.render_frame(scene, tmp_path / "truth.png")


def test_evaluate_split_equals_evaluate_and_writes_json(cli, scene, tmp_path):
    pred = str(tmp_path / "pred.h5")
    subprocess.run([cli, "infer", "--input", scene, "--output", pred, "--untrained", "--num-frames", "2", "--backend", "cpu"],
                   check=True, capture_output=True)
    split = flow4d.evaluate_split([pred], [scene], json=str(tmp_path / "m.json"))
    one = flow4d.evaluate(pred, scene)
    assert split["logs"] == 1 and split["frames"] == one["frames"] and split["table"] == one["table"]
    assert len(split["directions"]) > 0
    subprocess.run([cli, "eval", "--pred", pred, "--gt", scene, "--json", str(tmp_path / "cli.json")], check=True,
                   capture_output=True)
    assert (tmp_path / "m.json").read_text() == (tmp_path / "cli.json").read_text()  # what `eval --json` writes
    assert json.loads((tmp_path / "m.json").read_text())
    with pytest.raises(flow4d.Error, match="exists"):
        flow4d.evaluate_split([pred], [scene], json=str(tmp_path / "m.json"))
    with pytest.raises(flow4d.Error, match="one prediction per log"):
        flow4d.evaluate_split([pred, pred], [scene])


def test_selftest_passes_on_the_device(vulkan_available):
    r = flow4d.selftest(seed=3)
    assert r["passed"] and r["failed"] == 0, [c for c in r["checks"] if not c["passed"]]
    assert len(r["checks"]) > 10 and all(c["passed"] for c in r["checks"])
    assert any(c["op"].startswith("Flow4D") for c in r["checks"])
    with pytest.raises(flow4d.Error):
        flow4d.selftest(device="no such device")


def test_tune_writes_a_tuning_file_and_refuses_others(vulkan_available, tmp_path):
    default = flow4d.tune(scale="tiny", frames=2, repeats=1, variants=["r8c32w64o"], out=str(tmp_path / "t.json"))
    assert default["path"] == str(tmp_path / "t.json") and (tmp_path / "t.json").exists()
    assert default["measured"] > 0 and default["in_file"] >= default["measured"]
    assert all(s["kept"] for s in default["shapes"])
    (tmp_path / "mine.txt").write_text("not a tuning file")
    with pytest.raises(flow4d.Error, match="not a flow4d tuning file"):
        flow4d.tune(scale="tiny", frames=2, repeats=1, variants=["r8c32w64o"], out=str(tmp_path / "mine.txt"))
    assert (tmp_path / "mine.txt").read_text() == "not a tuning file"
    with pytest.raises(flow4d.Error, match="is not a conv variant"):
        flow4d.tune(variants=["r12w32o"])


def test_write_submission_zips_the_evaluated_sweeps(cli, tmp_path):
    if shutil.which("node") is None or not os.path.exists(os.path.join(ARROW, "node_modules", "apache-arrow")):
        if os.environ.get("FLOW4D_REQUIRE_DEVICE") == "1":  # CI installs Node.js and the library
            pytest.fail("Node.js or tools/arrow/node_modules is missing: run scripts/install-deps.sh")
        pytest.skip("Node.js and the Apache Arrow library are not installed (scripts/install-deps.sh installs them)")
    logs = tmp_path / "logs"
    logs.mkdir()
    flow4d.synthesize_log(logs / "log_a.h5", frames=3, seed=21, eval_every=1, eval_radius=15.0)
    subprocess.run([cli, "infer", "--dataset", str(logs), "--out-dir", str(tmp_path / "pred"), "--untrained",
                    "--num-frames", "2", "--backend", "cpu"], check=True, capture_output=True)
    s = flow4d.write_submission([str(logs)], str(tmp_path / "pred"), tmp_path / "sub.zip", arrow_dir=ARROW)
    assert s["logs"] == 1 and s["sweeps"] == 2 and s["rows"] > 0
    with zipfile.ZipFile(tmp_path / "sub.zip") as z:
        assert sorted(n.split("/")[0] for n in z.namelist()) == ["log_a", "log_a"]
    with pytest.raises(flow4d.Error, match="exists"):
        flow4d.write_submission([str(logs)], str(tmp_path / "pred"), tmp_path / "sub.zip", arrow_dir=ARROW)
