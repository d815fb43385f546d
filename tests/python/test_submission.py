# `flow4d submit` and `infer --into-log`: a generated two-log "test split" with eval masks is submitted in
# both leaderboard versions; every feather file is read back with the Apache Arrow JavaScript library that
# wrote it (tools/arrow/read_feather.mjs) and its file name, column order, dtypes and values are checked
# against the prediction, rounded to float16 by numpy (IEEE round to nearest even).
import json
import os
import shutil
import subprocess
import zipfile

import numpy as np
import pytest

import flow4d

ARROW = os.path.join(os.path.dirname(__file__), "..", "..", "tools", "arrow")


@pytest.fixture(scope="module")
def arrow():
    if shutil.which("node") is None or not os.path.exists(os.path.join(ARROW, "node_modules", "apache-arrow")):
        if os.environ.get("FLOW4D_REQUIRE_DEVICE") == "1":  # CI installs Node.js and the library
            pytest.fail("Node.js or tools/arrow/node_modules is missing: run scripts/install-deps.sh")
        pytest.skip("Node.js and the Apache Arrow library are not installed (scripts/install-deps.sh installs them)")
    return ARROW


@pytest.fixture(scope="module")
def split(cli, tmp_path_factory):
    """Two logs: frames 1 and 3 of log_a evaluated (5 frames), frames 0 and 1 of log_b (3 frames); eval
    masks hold the points within 15 m; predictions from the untrained model on the CPU executor."""
    root = tmp_path_factory.mktemp("split")
    logs, pred = root / "logs", root / "pred"
    logs.mkdir()
    for name, frames, every, seed in (("log_a", 5, 2, 21), ("log_b", 3, 1, 22)):
        subprocess.run([cli, "synth", "--out", str(logs / f"{name}.h5"), "--frames", str(frames), "--seed", str(seed),
                        "--eval-every", str(every), "--eval-radius", "15"], check=True, capture_output=True)
    subprocess.run([cli, "infer", "--dataset", str(logs), "--out-dir", str(pred), "--untrained", "--num-frames", "2",
                    "--backend", "cpu"], check=True, capture_output=True)
    return logs, pred


def read_feathers(arrow, paths):
    out = subprocess.run(["node", os.path.join(arrow, "read_feather.mjs"), *paths], check=True, capture_output=True, text=True)
    return json.loads(out.stdout)


def submit(cli, split, version, out, *extra):
    logs, pred = split
    return subprocess.run([cli, "submit", "--logs", str(logs), "--predictions", str(pred), "--version", str(version),
                           "--out", str(out), *extra], capture_output=True, text=True)


def expected_sweeps(split):
    """(log id, timestamp, points, eval mask, predicted flow, is_dynamic, pose flow) per evaluated sweep."""
    logs, pred = split
    for name in ("log_a", "log_b"):
        log = flow4d.OpenSceneFlowLog(str(logs / f"{name}.h5"))
        for i in range(len(log)):
            mask = np.asarray(log.truth(i)["eval_mask"])
            if mask.size == 0:
                continue
            frame, after = log[i], log[i + 1]
            flow, dynamic = flow4d.read_flow(str(pred / f"{name}_flow4d.h5"), log.timestamps[i])
            ego = flow4d.pose_flow(frame["points"], frame["pose"], after["pose"])
            yield name, log.timestamps[i], mask, np.asarray(flow), np.asarray(dynamic), np.asarray(ego)


def half(values):
    """float32 values as numpy rounds them to float16: bit patterns and widened values."""
    h = np.asarray(values, dtype=np.float32).astype(np.float16)
    return h.view(np.uint16).tolist(), h.astype(np.float64).tolist()


@pytest.mark.parametrize("version", [1, 2])
def test_submission_reads_back_with_arrow(cli, arrow, split, tmp_path, version):
    out = tmp_path / f"v{version}.zip"
    r = submit(cli, split, version, out)
    assert r.returncode == 0, r.stderr
    assert "2 log(s), 4 sweep(s)" in r.stdout, r.stdout
    with zipfile.ZipFile(out) as z:
        assert z.testzip() is None
        z.extractall(tmp_path / "x")
        names = sorted(z.namelist())
    expected = list(expected_sweeps(split))
    assert names == sorted(f"{log}/{ts}.feather" for log, ts, *_ in expected)
    tables = read_feathers(arrow, [str(tmp_path / "x" / n) for n in names])
    for log, ts, mask, flow, dynamic, ego in expected:
        columns = tables[str(tmp_path / "x" / f"{log}/{ts}.feather")]
        if version == 1:
            assert [c["name"] for c in columns] == ["flow_tx_m", "flow_ty_m", "flow_tz_m", "is_dynamic"]
            rows, values = flow[mask], None
            assert 0 < mask.sum() < mask.size, "the eval mask selects a subset"
            assert columns[3]["type"] == "Bool" and columns[3]["values"] == dynamic[mask].tolist()
        else:
            assert [c["name"] for c in columns] == ["is_valid", "flow_tx_m", "flow_ty_m", "flow_tz_m"]
            rows = flow - ego
            assert columns[0]["type"] == "Bool" and columns[0]["values"] == [True] * mask.size
        flow_columns = columns[:3] if version == 1 else columns[1:]
        for axis, c in enumerate(flow_columns):
            assert c["type"] == "Float16" and c["rows"] == len(rows)
            bits, widened = half(rows[:, axis])
            assert c["bits"] == bits, f"{log}/{ts} {c['name']}"
            assert c["values"] == widened


def test_float16_rounds_next_to_powers_of_two(arrow, tmp_path):
    """The values apache-arrow's own conversion gets wrong, through the same writer `submit` uses."""
    values = np.array([1.9996, 0.99951171875, 0.9997, 3.9993, 2047.9, 65519.0, -1.9996, 6.1e-5, 5.96e-8, 1e-9, 0.0],
                      dtype=np.float32)
    bits, widened = half(values)
    raw = tmp_path / "v.bin"
    raw.write_bytes(np.asarray(bits * 3, dtype=np.uint16).reshape(3, -1).T.copy().tobytes())
    manifest = tmp_path / "m.json"
    out = tmp_path / "v.feather"
    manifest.write_text(json.dumps({"files": [{"out": str(out), "rows": len(values), "version": 2, "data": str(raw)}]}))
    subprocess.run(["node", os.path.join(arrow, "write_feather.mjs"), str(manifest)], check=True)
    col = read_feathers(arrow, [str(out)])[str(out)][1]
    assert col["bits"] == bits and col["values"] == widened
    assert widened[0] == 2.0 and widened[3] == 4.0  # not 1 and 2, as vectorFromArray gives


def test_flow4d_rounding_equals_numpy(cli, arrow, split, tmp_path):
    """submit's own float -> float16 (not numpy's) made the bits above; here on values built to sit next to
    powers of two, half-way cases and subnormals, via a prediction file written by the Python API."""
    logs, pred = split
    log = flow4d.OpenSceneFlowLog(str(logs / "log_b.h5"))
    rng = np.random.default_rng(5)
    edges = np.array([1.9996, 0.99951171875, 1.0009765625 + 2 ** -11, 3.9993, -1.9996, 6.1e-5, 5.96e-8, 2.98e-8,
                      1e-9, 65519.0, -0.0], dtype=np.float32)
    sink = tmp_path / "pred"
    sink.mkdir()
    flows = {}
    for i, ts in enumerate(log.timestamps[:-1]):
        n = len(log[i]["points"])
        special = np.resize(edges, 3 * n).reshape(n, 3)
        special[::7] = rng.normal(size=special[::7].shape).astype(np.float32)
        _, dynamic = flow4d.read_flow(str(pred / "log_b_flow4d.h5"), ts)
        flows[ts] = (special, np.asarray(dynamic))
    flow4d.write_flow_file(str(sink / "log_b_flow4d.h5"), [(ts, fl, dy) for ts, (fl, dy) in flows.items()])
    out = tmp_path / "edges.zip"
    r = subprocess.run([cli, "submit", "--logs", str(logs / "log_b.h5"), "--predictions", str(sink), "--version", "1",
                        "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    with zipfile.ZipFile(out) as z:
        z.extractall(tmp_path / "x")
        name = sorted(z.namelist())[0]
    ts = name.split("/")[1].split(".")[0]
    mask = np.asarray(log.truth(log.timestamps.index(ts))["eval_mask"])
    columns = read_feathers(arrow, [str(tmp_path / "x" / name)])[str(tmp_path / "x" / name)]
    for axis in range(3):
        assert columns[axis]["bits"] == half(flows[ts][0][mask][:, axis])[0]


def test_bad_submissions_are_refused(cli, arrow, split, tmp_path):
    logs, pred = split
    out = tmp_path / "s.zip"
    assert submit(cli, split, 2, out).returncode == 0
    again = submit(cli, split, 2, out)
    assert again.returncode != 0 and "--force" in again.stderr  # an existing submission is kept
    assert submit(cli, split, 2, out, "--force").returncode == 0

    partial = tmp_path / "partial"
    partial.mkdir()
    shutil.copy(pred / "log_a_flow4d.h5", partial)
    r = submit(cli, (logs, partial), 2, tmp_path / "p.zip")
    assert r.returncode != 0 and "no prediction for log 'log_b'" in r.stderr
    assert not (tmp_path / "p.zip").exists()

    # A prediction that misses an evaluated sweep, and one with NaN flow.
    log = flow4d.OpenSceneFlowLog(str(logs / "log_b.h5"))
    first = flow4d.read_flow(str(pred / "log_b_flow4d.h5"), log.timestamps[0])
    flow4d.write_flow_file(str(partial / "log_b_flow4d.h5"), [(log.timestamps[0], *first)])
    r = submit(cli, (logs, partial), 2, tmp_path / "p.zip")
    assert r.returncode != 0 and "missing from the prediction" in r.stderr, r.stderr
    second = flow4d.read_flow(str(pred / "log_b_flow4d.h5"), log.timestamps[1])
    nan_flow = np.array(second[0])
    nan_flow[5] = np.nan
    flow4d.write_flow_file(str(partial / "log_b_flow4d.h5"), [(log.timestamps[0], *first),
                                                              (log.timestamps[1], nan_flow, second[1])], force=True)
    r = submit(cli, (logs, partial), 2, tmp_path / "p.zip")
    assert r.returncode != 0 and "non-finite" in r.stderr, r.stderr
    short = np.array(second[0])[:-1]
    flow4d.write_flow_file(str(partial / "log_b_flow4d.h5"), [(log.timestamps[0], *first),
                                                              (log.timestamps[1], short, second[1][:-1])], force=True)
    r = submit(cli, (logs, partial), 2, tmp_path / "p.zip")
    assert r.returncode != 0 and "rows" in r.stderr, r.stderr
    assert not (tmp_path / "p.zip").exists()
    assert not any(p.name.startswith("p.zip") for p in tmp_path.iterdir())  # no staging left behind

    # A log without eval masks is not a test split.
    subprocess.run([cli, "synth", "--out", str(tmp_path / "plain.h5"), "--frames", "2"], check=True, capture_output=True)
    r = subprocess.run([cli, "submit", "--logs", str(tmp_path / "plain.h5"), "--predictions", str(pred / "log_b_flow4d.h5"),
                        "--out", str(tmp_path / "q.zip")], capture_output=True, text=True)
    assert r.returncode != 0 and "eval_mask" in r.stderr


def test_into_log_results_are_read_by_eval_and_submit(cli, arrow, split, tmp_path):
    logs, pred = split
    log = logs / "log_a.h5"
    before = log.read_bytes()
    copy = tmp_path / "log_a.h5"
    common = [cli, "infer", "--input", str(log), "--untrained", "--num-frames", "2", "--backend", "cpu"]
    r = subprocess.run(common + ["--into-log", "flow4d", "--output", str(copy)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert log.read_bytes() == before  # the input is untouched
    # The in-log result equals the flow file's flow, frame by frame, and eval scores both the same.
    for ts in flow4d.OpenSceneFlowLog(str(log)).timestamps[:-1]:
        assert np.array_equal(flow4d.read_flow(str(copy), ts, result="flow4d")[0],
                              flow4d.read_flow(str(pred / "log_a_flow4d.h5"), ts)[0])
    a = subprocess.run([cli, "eval", "--pred", str(copy), "--result", "flow4d", "--gt", str(log)], capture_output=True, text=True)
    b = subprocess.run([cli, "eval", "--pred", str(pred / "log_a_flow4d.h5"), "--gt", str(log)], capture_output=True, text=True)
    assert a.returncode == 0 and a.stdout == b.stdout, a.stderr
    no_name = subprocess.run([cli, "eval", "--pred", str(copy), "--gt", str(log)], capture_output=True, text=True)
    assert no_name.returncode != 0 and "--result" in no_name.stderr
    png = tmp_path / "r.png"
    assert subprocess.run([cli, "render", "--log", str(copy), "--pred", str(copy), "--result", "flow4d", "--png", str(png)],
                          capture_output=True).returncode == 0 and png.stat().st_size > 0
    # A second run into the same copy needs --force; the input itself only with --in-place.
    assert subprocess.run(common + ["--into-log", "flow4d", "--output", str(copy)], capture_output=True).returncode != 0
    assert subprocess.run(common + ["--into-log", "flow", "--output", str(tmp_path / "x.h5")], capture_output=True).returncode != 0
    inplace = tmp_path / "inplace.h5"
    shutil.copy(log, inplace)
    r = subprocess.run([cli, "infer", "--input", str(inplace), "--untrained", "--num-frames", "2", "--backend", "cpu",
                        "--into-log", "flow4d", "--in-place"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert flow4d.OpenSceneFlowLog(str(inplace)).timestamps == flow4d.OpenSceneFlowLog(str(log)).timestamps
    # submit takes in-log results too.
    only = tmp_path / "only"
    only.mkdir()
    shutil.copy(copy, only / "log_a.h5")
    r = subprocess.run([cli, "submit", "--logs", str(log), "--predictions", str(only), "--result", "flow4d", "--version", "2",
                        "--out", str(tmp_path / "inlog.zip")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
