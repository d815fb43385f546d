# flow4d.train: a run from Python writes the weights the engine loads, reports every step, resumes from its
# checkpoint, and refuses bad options by name.
import csv

import pytest

import flow4d


def test_train_reports_each_step_and_resumes(scene, tmp_path):
    out = str(tmp_path / "w.safetensors")
    seen = []
    r = flow4d.train(scene, out, val=None, frames=2, steps=4, augment="none", seed=3,
                     progress=lambda step, total: seen.append((step, total)))
    assert [s["step"] for s, _ in seen] == [0, 1, 2, 3]
    assert all(total == 4 for _, total in seen)
    for s, _ in seen:
        assert s["loss"] > 0 and s["points"] > 0
        assert s["loss_slow"] + s["loss_mid"] + s["loss_fast"] == pytest.approx(s["loss"], rel=1e-6)
    assert r["first_step"] == 0 and r["steps"] == 4 and r["seconds"] > 0
    assert flow4d.Model(out).info["frames"] == 2
    with open(out + ".csv") as f:
        rows = [row for row in csv.DictReader(f) if row["kind"] == "train"]
    assert [float(row["loss"]) for row in rows] == pytest.approx([s["loss"] for s, _ in seen], rel=1e-6)

    # The same run asked for more steps resumes from its checkpoint (a constant rate may be extended).
    more = flow4d.train([scene], out, frames=2, steps=6, augment="none", seed=3, force=True)
    assert more["first_step"] == 4 and more["steps"] == 6
    exported = str(tmp_path / "exported.safetensors")
    flow4d.export_checkpoint(out + ".ckpt", exported)
    assert flow4d.Model(exported).info["frames"] == 2


def test_a_progress_callback_that_raises_stops_the_run(scene, tmp_path):
    def stop(step, total):
        if step["step"] == 1:
            raise KeyError("stop here")

    out = tmp_path / "w.safetensors"
    with pytest.raises(KeyError, match="stop here"):
        flow4d.train(scene, out, frames=2, steps=5, progress=stop)
    assert not out.exists(), "stopped at step 1 of 5: no weights written"


def test_options_reach_the_run(scene, tmp_path):
    full = tmp_path / "full.safetensors"
    flow4d.train(scene, full, frames=2, steps=1, augment="none", block="STDB-B")
    half = tmp_path / "half.safetensors"
    flow4d.train(scene, half, frames=2, steps=3, augment="none", block="STDB-B", voxel_size=0.25, half=True,
                 cosine=True, lr_min=1e-5, loss="deflow-relative", reverse_time=False, log_every=1)
    info = flow4d.Model(str(half)).info
    assert info["block"] == "STDB-B"
    assert info["voxel_size"] == pytest.approx(0.25)
    assert half.stat().st_size < 0.6 * full.stat().st_size, "float16 weights: half the bytes of the same block in float32"
    with open(str(half) + ".csv") as f:
        lrs = [float(row["lr"]) for row in csv.DictReader(f) if row["kind"] == "train"]
    assert lrs[0] > lrs[1] > lrs[2], "a cosine schedule"


def test_deltaflow_trains_with_its_own_options(scene, tmp_path):
    out = tmp_path / "deltaflow.safetensors"
    flow4d.train(scene, out, frames=2, steps=2, augment="none", model="deltaflow", planes=[16] * 10,
                 num_layer=[1] * 9)
    info = flow4d.Model(str(out)).info
    assert info["model"] == "deltaflow" and info["block"] == ""
    with pytest.raises(flow4d.Error, match="--block STDB-B is a Flow4D block type"):
        flow4d.train(scene, tmp_path / "other.safetensors", model="deltaflow", block="STDB-B")


def test_bad_options_are_refused_by_name(scene, tmp_path):
    out = str(tmp_path / "w.safetensors")
    with pytest.raises(flow4d.Error, match="no option 'stepz'"):
        flow4d.train(scene, out, stepz=3)
    with pytest.raises(flow4d.Error, match="augment must be full, mirror or none"):
        flow4d.train(scene, out, augment="sideways")
    with pytest.raises(flow4d.Error, match="option 'steps' cannot take"):
        flow4d.train(scene, out, steps="many")
    with pytest.raises(flow4d.Error, match="does not exist"):
        flow4d.train(str(tmp_path / "missing.h5"), out)
    with pytest.raises(flow4d.Error, match="frames must be 2 .. 5"):
        flow4d.train(scene, out, frames=7)
    with pytest.raises(flow4d.Error, match="train must be a path or a list of paths"):
        flow4d.train(3, out)
    with pytest.raises(flow4d.Error, match="out must be a path"):
        flow4d.train(scene, 3)
