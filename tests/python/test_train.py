# flow4d.train: a run from Python writes the weights the engine loads, reports every step, resumes from its
# checkpoint, and refuses bad options by name.
import csv

import pytest

import flow4d


def test_train_reports_each_step_and_resumes(scene, tmp_path):
    out = str(tmp_path / "w.safetensors")
    seen = []
    r = flow4d.train(scene, out, frames=2, steps=4, augment="none", seed=3,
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

    with pytest.raises(KeyError, match="stop here"):
        flow4d.train(scene, str(tmp_path / "w.safetensors"), frames=2, steps=5, progress=stop)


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
