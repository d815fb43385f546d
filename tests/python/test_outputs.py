# No command writes over one of its inputs, leaves a temporary behind or writes a file a later command cannot
# read: the repros of the second hardening round (issue 43), each run as the user ran it. The rule itself is
# held in tests/outputs_test.cpp.
import hashlib
import os
import signal
import subprocess
import threading
import time
import zipfile

import numpy as np
import pytest

import flow4d

WEIGHTS = os.path.join(os.path.dirname(__file__), "..", "..", "tools", "weights", "flow4d-2f-synth.safetensors")
INFER = ["--backend", "cpu", "--num-frames", "2"]


def digest(path):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def run(cli, *args):
    return subprocess.run([cli, *map(str, args)], capture_output=True, text=True)


def refused(result, words="is the input"):
    assert result.returncode != 0, result.stdout + result.stderr
    assert words in result.stderr, result.stderr
    return result


@pytest.fixture()
def files(cli, tmp_path):
    """A 3-frame log with eval masks, weights, and the log's predictions in pred/."""
    (tmp_path / "logs").mkdir()
    log = tmp_path / "logs" / "aaa.h5"
    run(cli, "synth", "--out", log, "--frames", "3", "--seed", "3", "--eval-every", "1", "--eval-radius", "15")
    weights = tmp_path / "w.safetensors"
    weights.write_bytes(open(WEIGHTS, "rb").read())
    r = run(cli, "infer", "--dataset", tmp_path / "logs", "--out-dir", tmp_path / "pred", "--untrained", *INFER)
    assert r.returncode == 0, r.stderr
    return {"dir": tmp_path, "log": log, "weights": weights, "pred": tmp_path / "pred"}


def test_submit_never_replaces_an_input_log(cli, files):  # defect 1
    before = digest(files["log"])
    refused(run(cli, "submit", "--logs", files["dir"] / "logs", "--predictions", files["pred"], "--out", files["log"],
                "--force"))
    assert digest(files["log"]) == before


def test_infer_and_convert_never_replace_weights_trace_or_poses(cli, files):  # defect 2
    w, log, d = files["weights"], files["log"], files["dir"]
    before = digest(w)
    refused(run(cli, "infer", "--weights", w, "--input", log, "--output", w, "--force", *INFER))
    refused(run(cli, "infer", "--weights", w, "--input", log, "--output", d / "f.h5", "--trace", w, "--force", *INFER))
    refused(run(cli, "infer", "--weights", w, "--input", log, "--into-log", "r", "--output", w, "--force", *INFER))
    engine = flow4d.Engine(flow4d.Model(str(w)), backend="cpu")
    with pytest.raises(flow4d.Error, match="is the input"):
        engine.predict_log(str(log), str(w), force=True)
    assert digest(w) == before
    sweeps = d / "sweeps"
    sweeps.mkdir()
    for i in range(3):
        np.zeros((10, 4), np.float32).tofile(sweeps / f"{i:06d}.bin")
    poses = d / "poses.txt"
    poses.write_text("1 0 0 0 0 1 0 0 0 0 1 0\n" * 3)
    before = digest(poses)
    refused(run(cli, "convert", "--input", sweeps, "--poses", poses, "--ground", "none", "--output", poses, "--force"))
    refused(run(cli, "convert", "--input", sweeps, "--poses", poses, "--ground", "none",
                "--output", sweeps / "000000.bin", "--force"))
    assert digest(poses) == before


def test_train_outputs_obey_inputs_and_force(cli, files):  # defect 3
    d, init = files["dir"], files["weights"]
    before = digest(init)
    train = ["train", "--train", d / "logs", "--steps", "1", "--frames", "2"]
    refused(run(cli, *train, "--init", init, "--csv", init, "--out", d / "C.safetensors"))
    assert digest(init) == before
    for existing in ("C.safetensors.csv", "C.safetensors.png"):
        (d / existing).write_text("mine")
        refused(run(cli, *train, "--out", d / "C.safetensors"), "exists; pass --force")
        assert (d / existing).read_text() == "mine"
        (d / existing).unlink()
    refused(run(cli, *train, "--csv", d / "C.safetensors", "--out", d / "C.safetensors"), "same file")


@pytest.mark.parametrize("name", ["..h5", "...h5", ".hidden.h5"])
def test_submit_refuses_log_ids_that_are_not_plain_names(cli, files, name):  # defect 4
    logs = files["dir"] / "odd"
    logs.mkdir()
    os.link(files["log"], logs / name)
    out = files["dir"] / "sub" / "s.zip"
    out.parent.mkdir()
    refused(run(cli, "submit", "--logs", logs / name, "--predictions", files["pred"] / "aaa_flow4d.h5", "--out", out),
            "its id")
    assert os.listdir(out.parent) == [] and sorted(os.listdir(files["dir"])) == sorted(
        ["logs", "pred", "w.safetensors", "odd", "sub"])


@pytest.mark.parametrize("stems,pose_format,match", [
    (["1634567890.000000", "1634567890.100000", "1634567890.200000"], "tum", "timestamp"),
    (["scan_000000", "scan_000001", "scan_000002"], "kitti", "order"),
])
def test_converted_sweeps_are_read_back_by_infer(cli, tmp_path, stems, pose_format, match):  # defect 5
    sweeps = tmp_path / "sweeps"
    sweeps.mkdir()
    rng = np.random.default_rng(1)
    for s in stems:
        pts = np.concatenate([rng.uniform(-20, 20, (300, 2)), rng.uniform(0, 2, (300, 1)), np.zeros((300, 1))], 1)
        pts.astype(np.float32).tofile(sweeps / f"{s}.bin")
    poses = tmp_path / "poses.txt"
    if pose_format == "tum":
        poses.write_text("".join(f"{s} {0.5 * i} 0 0 0 0 0 1\n" for i, s in enumerate(stems)))
    else:
        poses.write_text("".join(f"1 0 0 {0.5 * i} 0 1 0 0 0 0 1 0\n" for i in range(3)))
    log = tmp_path / "T.h5"
    r = run(cli, "convert", "--input", sweeps, "--poses", poses, "--pose-format", pose_format, "--match", match,
            "--ground", "none", "--output", log)
    assert r.returncode == 0, r.stderr
    assert "frames named by" in r.stdout
    r = run(cli, "infer", "--untrained", *INFER, "--input", log, "--output", tmp_path / "f.h5")
    assert r.returncode == 0, r.stderr
    stamps = flow4d.OpenSceneFlowLog(str(log)).timestamps
    assert len(stamps) == 3 and stamps == sorted(stamps, key=int)
    if pose_format == "tum":
        assert stamps[1] == "1634567890100000000"


def test_in_place_keeps_links_and_permissions(cli, files):  # defect 7
    d, log = files["dir"], files["log"]
    link = d / "link.h5"
    os.symlink(log, link)
    os.chmod(log, 0o400)
    r = run(cli, "infer", "--untrained", *INFER, "--input", link, "--into-log", "r", "--in-place")
    assert r.returncode == 0, r.stderr
    assert os.path.islink(link)
    assert os.stat(log).st_mode & 0o777 == 0o400
    assert len(flow4d.read_flow(str(log), flow4d.OpenSceneFlowLog(str(log)).timestamps[0], result="r")[0]) > 0
    os.chmod(log, 0o600)
    os.link(log, d / "hard.h5")
    before = digest(log)
    refused(run(cli, "infer", "--untrained", *INFER, "--input", log, "--into-log", "s", "--in-place"), "hard links")
    assert digest(log) == before


def test_an_unwritable_output_is_refused_before_any_work(cli, files):  # defect 14
    start = time.monotonic()
    refused(run(cli, "infer", "--untrained", *INFER, "--input", files["log"], "--output", "/proc/flow4d.h5"),
            "cannot create a file in '/proc'")
    r = refused(run(cli, "train", "--train", files["log"], "--steps", "50", "--frames", "2", "--out",
                    "/proc/w.safetensors"), "cannot create a file in '/proc'")
    assert "step" not in r.stdout
    assert time.monotonic() - start < 60


def long_sweep_directory(tmp_path, frames=40, points=20000):
    sweeps = tmp_path / "sweeps"
    sweeps.mkdir()
    rng = np.random.default_rng(2)
    for i in range(frames):
        pts = np.concatenate([rng.uniform(-40, 40, (points, 2)), rng.uniform(-1, 3, (points, 2))], 1)
        pts.astype(np.float32).tofile(sweeps / f"{i:06d}.bin")
    (tmp_path / "poses.txt").write_text("".join(f"1 0 0 {0.1 * i} 0 1 0 0 0 0 1 0\n" for i in range(frames)))
    return sweeps, tmp_path / "poses.txt"


def test_ctrl_c_leaves_nothing_behind(cli, tmp_path):  # defect 15
    sweeps, poses = long_sweep_directory(tmp_path)
    out = tmp_path / "flow_out"
    p = subprocess.Popen([cli, "infer", "--untrained", *INFER, "--input", str(sweeps), "--poses", str(poses),
                          "--ground", "none", "--output", str(out)], stderr=subprocess.PIPE, text=True)
    time.sleep(1.0)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert "interrupted" in err
    assert sorted(os.listdir(tmp_path)) == ["poses.txt", "sweeps"], os.listdir(tmp_path)


def test_predict_log_stops_at_ctrl_c(tmp_path):  # defect 16
    """Without a progress callback (with one, Python's own loop saw the signal) Ctrl-C used to wait for the
    whole log, and the output was written."""
    sweeps, poses = long_sweep_directory(tmp_path)
    source = flow4d.SweepDirectory(str(sweeps), poses=str(poses), ground="none")
    engine = flow4d.Engine(flow4d.Model.untrained(frames=2), backend="cpu", ground="none")
    timer = threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT))
    start = time.monotonic()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        engine.predict_log(source, str(tmp_path / "f.h5"))
    timer.join()
    assert not (tmp_path / "f.h5").exists(), f"ran to the end ({time.monotonic() - start:.1f} s)"
    assert sorted(os.listdir(tmp_path)) == ["poses.txt", "sweeps"]


def test_zip_names_of_non_ascii_logs_are_flagged_utf8(cli, files, tmp_path):  # defect 18
    arrow = os.path.join(os.path.dirname(__file__), "..", "..", "tools", "arrow")
    if not os.path.exists(os.path.join(arrow, "node_modules", "apache-arrow")):
        if os.environ.get("FLOW4D_REQUIRE_DEVICE") == "1":
            pytest.fail("tools/arrow/node_modules is missing: run scripts/install-deps.sh")
        pytest.skip("the Apache Arrow library is not installed (scripts/install-deps.sh installs it)")
    logs = tmp_path / "ünï"
    logs.mkdir()
    os.link(files["log"], logs / "ünïcode.h5")
    out = tmp_path / "s.zip"
    r = run(cli, "submit", "--logs", logs / "ünïcode.h5", "--predictions", files["pred"] / "aaa_flow4d.h5", "--out", out)
    assert r.returncode == 0, r.stderr
    with zipfile.ZipFile(out) as z:
        infos = z.infolist()
    assert infos and all(i.filename.startswith("ünïcode/") and i.flag_bits & 0x800 for i in infos)


def test_match_tolerance_must_be_a_time(cli, tmp_path):  # defect 20: --match-tolerance nan was accepted
    sweeps, poses = long_sweep_directory(tmp_path, frames=3, points=10)
    tum = tmp_path / "tum.txt"
    tum.write_text("".join(f"{i} 0 0 0 0 0 0 1\n" for i in range(3)))
    for bad in ("nan", "-1", "inf"):
        refused(run(cli, "convert", "--input", sweeps, "--poses", tum, "--pose-format", "tum", "--match", "timestamp",
                    "--match-tolerance", bad, "--ground", "none", "--output", tmp_path / "T.h5"), "is not a time")
    assert not (tmp_path / "T.h5").exists()
