# Parameters the library checks, seen from Python and the command: ground segmentation's (every field, and
# the grids its sizes imply) and pose_flow's poses. Each is refused with flow4d.Error naming the value, at
# once, where before a NaN marked nothing as ground, a tiny cell took 23.6 s and 6.8 GB or raised
# MemoryError, and a pose that is not rigid gave finite nonsense or NaN.
import math
import os
import subprocess
import time

import numpy as np
import pytest

import flow4d


def plane(n=5000, seed=3):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-40, 40, (n, 2))
    return np.column_stack([xy, np.full(n, -1.73)]).astype(np.float32)


@pytest.mark.parametrize("keyword, value, words", [
    ("ground_z", math.nan, "ground_z nan m must be finite"),
    ("threshold", math.nan, "threshold nan m"),
    ("bin_size", 0, "bin_size 0 m must be > 0"),
    ("bin_size", -1, "bin_size -1 m"),
    ("bin_size", 1e-6, r"bin_size 1e-06 m over max_range 120 m makes \d+ range bins per segment \(limit 8192\)"),
    ("max_range", 1e9, "max_range 1e\\+09 m must be > 0 and at most 10000 m"),
    ("refine_cell", 1e-3, r"refine_cell 0.001 m over max_range 120 m makes 240000 x 240000 cells \(limit 4194304"),
    ("refine_cell", 0.01, "24000 x 24000 cells.*raise refine_cell"),
    ("refine_cell", math.inf, "refine_cell inf m"),
    ("max_slope", -0.1, "max_slope -0.1"),
    ("segments", 2, "segments 2 must be 3 .. 4096"),
    ("segments", -1, "segments -1 must be 3 .. 4096"),
    ("segments", 2**40, "segments 1099511627776 must be"),
])
def test_segment_ground_refuses_bad_parameters_at_once(keyword, value, words):
    points = plane()
    start = time.monotonic()
    with pytest.raises(flow4d.Error, match="ground segmentation: .*" + words):
        flow4d.segment_ground(points, **{keyword: value})
    assert time.monotonic() - start < 0.5


def test_segment_ground_parameter_types():
    with pytest.raises(TypeError, match="segments must be an integer"):
        flow4d.segment_ground(plane(10), segments=3.5)
    with pytest.raises(TypeError, match="bin_size must be a number"):
        flow4d.segment_ground(plane(10), bin_size="wide")


def test_segment_ground_accepts_the_defaults_and_refinement_off():
    points = plane()
    assert flow4d.segment_ground(points).mean() > 0.9
    assert np.array_equal(flow4d.segment_ground(points, refine_cell=0, segments=np.int64(360)),
                          flow4d.segment_ground(points, refine_cell=0.0))


def test_engine_with_bad_ground_params_fails_at_construction():
    model = flow4d.Model.untrained(frames=2)
    with pytest.raises(flow4d.Error, match="ground_z nan m must be finite"):
        flow4d.Engine(model, backend="cpu", ground="auto", ground_z=math.nan)
    with pytest.raises(flow4d.Error, match="ground_z inf m"):
        flow4d.Engine(model, backend="cpu", ground="auto", ground_z=1e300)


def test_cli_ground_options_are_checked(cli, scene, tmp_path):
    out = str(tmp_path / "bad.h5")
    for command in (["infer", "--untrained", "--num-frames", "2", "--backend", "cpu", "--input", scene,
                     "--output", out],
                    ["convert", "--input", scene, "--output", out]):
        r = subprocess.run([cli] + command + ["--ground", "auto", "--ground-z", "nan"], capture_output=True, text=True)
        assert r.returncode != 0, command[0]
        assert "ground_z nan m must be finite" in r.stderr, r.stderr
        assert not os.path.exists(out), command[0]


def test_pose_flow_refuses_poses_predict_refuses():
    p = plane(20)
    eye = np.eye(4)
    with pytest.raises(flow4d.Error, match="pose_flow: next_pose: pose's bottom row is not 0 0 0 1"):
        flow4d.pose_flow(p, eye, 2 * eye)
    with pytest.raises(flow4d.Error, match="pose_flow: pose: pose's bottom row"):
        flow4d.pose_flow(p, np.zeros((4, 4)), eye)
    with pytest.raises(flow4d.Error, match=r"pose_flow: pose: pose is not rigid \(\|R\^T R - I\| up to 3"):
        flow4d.pose_flow(p, np.diag([2.0, 2.0, 2.0, 1.0]), eye)
    moved = eye.copy()
    moved[0, 3] = 1.5
    flow = flow4d.pose_flow(p, eye, moved)  # a rigid pair passes: the vehicle moved 1.5 m forward
    assert flow.shape == p.shape and np.allclose(flow, [-1.5, 0, 0])
