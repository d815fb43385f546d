#!/usr/bin/python3
"""The checkpoint converter against checkpoints written by real torch.save (Debian's python3-torch and
python3-omegaconf): all 527 official entries in a Lightning-like dict convert, load in the flow4d
command, and keep every value; a pickle that calls a system function is refused; missing, extra and
mis-shaped keys are named. Exits 77 (CTest: skipped) where torch or omegaconf cannot be imported.

    checkpoint_test.py FLOW4D_BINARY CONVERTER
"""
import json
import os
import pickle
import struct
import subprocess
import sys
import tempfile
import unittest
import zipfile

try:
    import numpy as np
    import torch
    from omegaconf import OmegaConf
except ImportError as e:  # optional test dependency
    print(f"SKIP: {e} (install python3-torch python3-omegaconf, or FLOW4D_WITH_TORCH=1 scripts/install-deps.sh)")
    sys.exit(77)

FLOW4D, CONVERTER = sys.argv[1], sys.argv[2]
sys.path.insert(0, os.path.dirname(CONVERTER))
import convert_checkpoint as cc  # noqa: E402  (the layout table, to build test checkpoints)


def lightning_checkpoint(drop=None, extra=None, reshape=None, frames=5):
    gen = torch.Generator().manual_seed(0)
    sd = {}
    for name, shape in cc.official_shapes().items():
        if name == drop:
            continue
        if name.endswith("num_batches_tracked"):
            t = torch.tensor(1234, dtype=torch.int64)
        else:
            t = torch.randn(*shape, generator=gen) if shape else torch.randn((), generator=gen)
            if name.endswith("running_var"):
                t = t.abs() + 0.1  # a variance, as training leaves it (the loader refuses negative ones)
        if name == reshape:
            t = t.reshape(-1)
        sd["model." + name] = t
    # Views: a transposed (non-contiguous) tensor and one at a storage offset, as real training leaves them.
    big = torch.randn(32, 40, generator=gen)
    sd["model.pointhead_3D.PPmodel_flow.0.weight"] = big[:, 8:].t()  # strides (1, 40), offset 8
    sd["model.pointhead_3D.PPmodel_flow.0.bias"] = big[3, 4:36]
    if extra:
        sd["model." + extra] = torch.zeros(3)
    cfg = OmegaConf.create({"model": {"name": "flow4d", "target": {
        "voxel_size": [0.2, 0.2, 0.2], "point_cloud_range": [-51.2, -51.2, -3.2, 51.2, 51.2, 3.2],
        "num_frames": frames, "grid_feature_size": [512, 512, 32]}}, "lr": 1e-3, "seed": 42})
    return {"epoch": 14, "global_step": 12345, "pytorch-lightning_version": "2.0.1",
            "state_dict": sd, "hyper_parameters": {"cfg": cfg, "eval": False},
            "optimizer_states": [{"state": {0: {"exp_avg": torch.zeros(4)}}, "param_groups": [{"lr": 1e-3}]}],
            "lr_schedulers": []}


def read_safetensors(path):
    with open(path, "rb") as f:
        n = struct.unpack("<Q", f.read(8))[0]
        header = json.loads(f.read(n))
        base = 8 + n
        out = {}
        for name, e in header.items():
            if name == "__metadata__":
                continue
            f.seek(base + e["data_offsets"][0])
            count = (e["data_offsets"][1] - e["data_offsets"][0]) // 4
            out[name] = np.frombuffer(f.read(count * 4), "<f4").reshape(e["shape"])
        return header["__metadata__"], out


class ConverterTest(unittest.TestCase):
    def setUp(self):
        self.dir = tempfile.TemporaryDirectory()
        self.ckpt = os.path.join(self.dir.name, "flow4d.ckpt")
        self.out = os.path.join(self.dir.name, "flow4d.safetensors")

    def tearDown(self):
        self.dir.cleanup()

    def convert(self, *extra):
        return subprocess.run([sys.executable, CONVERTER, self.ckpt, self.out, *extra], capture_output=True, text=True)

    def test_official_layout_converts_loads_and_keeps_values(self):
        ck = lightning_checkpoint()
        self.assertEqual(len(ck["state_dict"]), 527)
        torch.save(ck, self.ckpt)
        r = self.convert()
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("4,603,059 learnable parameters", r.stdout)
        meta, tensors = read_safetensors(self.out)
        self.assertEqual(meta["num_frames"], "5")
        self.assertEqual(json.loads(meta["point_cloud_range"]), [-51.2, -51.2, -3.2, 51.2, 51.2, 3.2])
        self.assertEqual(len(tensors), 527 - 86)  # num_batches_tracked counters are dropped
        for name, t in ck["state_dict"].items():
            key = name[len("model."):]
            if key.endswith("num_batches_tracked"):
                continue
            np.testing.assert_array_equal(tensors[key], t.numpy(), err_msg=key)
        r = subprocess.run([FLOW4D, "weights", self.out], capture_output=True, text=True)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("4603059 learnable parameters", r.stdout)
        self.assertIn("5 frames", r.stdout)
        self.assertIn("grid 512 x 512 x 32 x 5", r.stdout)

    def test_num_frames_comes_from_the_checkpoint(self):
        torch.save(lightning_checkpoint(frames=2), self.ckpt)
        self.assertEqual(self.convert().returncode, 0)
        r = subprocess.run([FLOW4D, "weights", self.out], capture_output=True, text=True)
        self.assertIn("2 frames", r.stdout)

    def test_pickle_that_calls_a_system_function_is_refused(self):
        marker = os.path.join(self.dir.name, "pwned")

        class Evil:
            def __reduce__(self):
                return (os.system, (f"touch {marker}",))

        with zipfile.ZipFile(self.ckpt, "w") as z:
            z.writestr("archive/data.pkl", pickle.dumps({"state_dict": Evil()}, protocol=2))
            z.writestr("archive/version", "3\n")
        r = self.convert()
        self.assertEqual(r.returncode, 1)
        self.assertIn("allow-list", r.stderr)
        self.assertIn("system", r.stderr)
        self.assertFalse(os.path.exists(marker), "the pickle ran code")
        self.assertFalse(os.path.exists(self.out))

    def test_missing_extra_and_misshaped_keys_are_named(self):
        for kwargs, needle in ((dict(drop="network_4D.STDB_2_1_1.temporal_conv_2.weight"), "network_4D.STDB_2_1_1.temporal_conv_2.weight"),
                               (dict(extra="network_4D.STDB_9_9_9.bogus"), "network_4D.STDB_9_9_9.bogus"),
                               (dict(reshape="network_4D.up_subm_2.weight"), "network_4D.up_subm_2.weight")):
            torch.save(lightning_checkpoint(**kwargs), self.ckpt)
            r = self.convert("--force")
            self.assertEqual(r.returncode, 1, kwargs)
            self.assertIn(needle, r.stderr)

    def test_existing_output_is_kept_without_force(self):
        torch.save(lightning_checkpoint(), self.ckpt)
        with open(self.out, "w") as f:
            f.write("precious")
        r = self.convert()
        self.assertEqual(r.returncode, 1)
        with open(self.out) as f:
            self.assertEqual(f.read(), "precious")
        self.assertEqual(self.convert("--force").returncode, 0)

    def test_not_a_checkpoint(self):
        with open(self.ckpt, "wb") as f:
            f.write(b"\x80\x02}q\x00.")  # a bare pickle, not a torch zip
        r = self.convert()
        self.assertEqual(r.returncode, 1)
        self.assertIn("not a torch zip checkpoint", r.stderr)


if __name__ == "__main__":
    unittest.main(argv=[sys.argv[0], "-v"])
