#!/usr/bin/python3
"""The checkpoint converter against checkpoints written by real torch.save (Debian's python3-torch and
python3-omegaconf): all 527 official Flow4D entries in a Lightning-like dict convert, load in the flow4d
command, and keep every value; so do DeltaFlow's (MinkUNet18, with its options in the metadata), and the
layout counts of DeltaFlow's variants are OpenSceneFlow's; a pickle that calls a system function is
refused; missing, extra and mis-shaped keys are named; DeltaFlow options the engine does not implement, a
grid the engine would voxelize differently and models it does not run are refused by name. Exits 77
(CTest: skipped) where torch or omegaconf cannot be imported.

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


def random_state_dict(shapes, gen, drop=None, reshape=None):
    sd = {}
    for name, shape in shapes.items():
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
    return sd


def lightning_dict(sd, cfg):
    return {"epoch": 14, "global_step": 12345, "pytorch-lightning_version": "2.0.1",
            "state_dict": sd, "hyper_parameters": {"cfg": cfg, "eval": False},
            "optimizer_states": [{"state": {0: {"exp_avg": torch.zeros(4)}}, "param_groups": [{"lr": 1e-3}]}],
            "lr_schedulers": []}


def lightning_checkpoint(drop=None, extra=None, reshape=None, frames=5, target_class=None):
    gen = torch.Generator().manual_seed(0)
    sd = random_state_dict(cc.official_shapes(), gen, drop, reshape)
    # Views: a transposed (non-contiguous) tensor and one at a storage offset, as real training leaves them.
    big = torch.randn(32, 40, generator=gen)
    sd["model.pointhead_3D.PPmodel_flow.0.weight"] = big[:, 8:].t()  # strides (1, 40), offset 8
    sd["model.pointhead_3D.PPmodel_flow.0.bias"] = big[3, 4:36]
    if extra:
        sd["model." + extra] = torch.zeros(3)
    target = {"voxel_size": [0.2, 0.2, 0.2], "point_cloud_range": [-51.2, -51.2, -3.2, 51.2, 51.2, 3.2],
              "num_frames": frames, "grid_feature_size": [512, 512, 32]}
    if target_class:
        target["_target_"] = target_class
    cfg = OmegaConf.create({"model": {"name": "flow4d", "target": target}, "lr": 1e-3, "seed": 42})
    return lightning_dict(sd, cfg)


# DeltaFlow as OpenSceneFlow's README trains it: 0.15 m voxels over +-38.4 m / +-3 m, five frames, MinkUNet18.
PLANES = [16, 32, 64, 128, 256, 256, 128, 64, 32, 16]
README_RANGE = [-38.4, -38.4, -3.0, 38.4, 38.4, 3.0]
TINY = dict(layout=([16] * 10, [1] * 9))  # a small valid layout, for the refusals


def deltaflow_checkpoint(layout=(PLANES, [2] * 9), drop=None, extra=None, name="deltaflow", **options):
    """A DeltaFlow checkpoint with random weights of layout (planes, num_layer). options replace (None:
    remove) keys of cfg.model.target, which otherwise says that layout, the README geometry, decay 0.4 and
    the default decoder."""
    planes, num_layer = layout
    sd = random_state_dict(cc.deltaflow_shapes(planes, num_layer), torch.Generator().manual_seed(1), drop)
    if extra:
        sd["model." + extra] = torch.zeros(3)
    target = {"_target_": "src.models.DeltaFlow", "voxel_size": [0.15] * 3, "point_cloud_range": README_RANGE,
              "grid_feature_size": [512, 512, 40], "num_frames": 5, "planes": list(planes),
              "num_layer": list(num_layer), "decay_factor": 0.4, "decoder_option": "default"}
    for k, v in options.items():
        if v is None:
            target.pop(k, None)
        else:
            target[k] = v
    cfg = {"model": {"name": name, "target": target}, "lr": 2e-4, "seed": 42}
    for k in ("voxel_size", "point_cloud_range", "num_frames"):  # the top-level copies OpenSceneFlow keeps
        if k in target:
            cfg[k] = target[k]
    return lightning_dict(sd, OmegaConf.create(cfg))


def layout_counts(shapes):
    """(state_dict entries, learnable parameters): running statistics and counters are not learned."""
    learned = [s for k, s in shapes.items() if "running_" not in k and not k.endswith("num_batches_tracked")]
    return len(shapes), sum(int(np.prod(s)) for s in learned)


def read_safetensors(path):
    with open(path, "rb") as f:
        n = struct.unpack("<Q", f.read(8))[0]
        header = json.loads(f.read(n))
        base = 8 + n
        out = {}
        for name, e in header.items():
            if name == "__metadata__":
                continue
            assert e["dtype"] == "F32", (name, e["dtype"])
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
        self.assertEqual(meta["model"], "flow4d")
        self.assertEqual(meta["block"], "STDB-P")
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

    def test_values_the_loader_refuses_are_refused_here(self):
        for key, value, message in (("embedder_4D.feature_net.pfn_layers.0.1.running_var", -1.0, "negative variance"),
                                    ("pointhead_3D.PPmodel_flow.3.bias", 3e6, "above 1e6")):
            ck = lightning_checkpoint()
            ck["state_dict"]["model." + key][0] = value
            torch.save(ck, self.ckpt)
            r = self.convert()
            self.assertNotEqual(r.returncode, 0)
            self.assertIn(message, r.stderr)
            self.assertIn(key, r.stderr)
            self.assertFalse(os.path.exists(self.out))
        torch.save(lightning_checkpoint(frames="five"), self.ckpt)
        r = self.convert()
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("num_frames 'five' is not a whole number", r.stderr)
        self.assertNotIn("Traceback", r.stderr)

    def test_flow4d_named_by_its_class_converts(self):
        torch.save(lightning_checkpoint(target_class="src.models.Flow4D"), self.ckpt)
        r = self.convert()
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("Flow4D STDB-P", r.stdout)
        self.assertEqual(read_safetensors(self.out)[0]["model"], "flow4d")

    def test_deltaflow_converts_loads_and_keeps_values(self):
        ck = deltaflow_checkpoint()
        self.assertEqual(len(ck["state_dict"]), 316)
        torch.save(ck, self.ckpt)
        r = self.convert()
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("DeltaFlow (num_layer [2,2,2,2,2,2,2,2,2], decay 0.4)", r.stdout)
        self.assertIn("19,938,339 learnable parameters", r.stdout)
        meta, tensors = read_safetensors(self.out)
        self.assertEqual(meta["format"], cc.FORMAT)
        self.assertEqual(meta["model"], "deltaflow")
        self.assertEqual(meta["num_frames"], "5")
        self.assertEqual(json.loads(meta["voxel_size"]), [0.15] * 3)
        self.assertEqual(json.loads(meta["point_cloud_range"]), README_RANGE)
        self.assertEqual(json.loads(meta["planes"]), PLANES)
        self.assertEqual(json.loads(meta["num_layer"]), [2] * 9)
        self.assertEqual(json.loads(meta["decay_factor"]), 0.4)
        self.assertEqual(meta["decoder_option"], "default")
        self.assertEqual(meta["source"], "flow4d.ckpt")
        self.assertNotIn("block", meta)
        counters = [k for k in ck["state_dict"] if k.endswith("num_batches_tracked")]
        self.assertEqual(len(tensors), 316 - len(counters))
        for name, t in ck["state_dict"].items():
            if not name.endswith("num_batches_tracked"):
                np.testing.assert_array_equal(tensors[name[len("model."):]], t.numpy(), err_msg=name)
        r = subprocess.run([FLOW4D, "weights", self.out], capture_output=True, text=True)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("deltaflow", r.stdout.lower())

    def test_deltaflow_without_decay_and_decoder_gets_the_class_defaults(self):
        torch.save(deltaflow_checkpoint(layout=(PLANES, [1] * 9), decay_factor=None, decoder_option=None,
                                        grid_feature_size=None), self.ckpt)
        r = self.convert()
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("10,575,715 learnable parameters", r.stdout)
        meta = read_safetensors(self.out)[0]
        self.assertEqual(json.loads(meta["decay_factor"]), 1.0)
        self.assertEqual(meta["decoder_option"], "default")
        self.assertEqual(json.loads(meta["num_layer"]), [1] * 9)

    def test_deltaflow_layout_counts(self):
        for num_layer, counts in (([2] * 9, (316, 19_938_339)),  # MinkUNet18, the default
                                  ([1] * 9, (220, 10_575_715)),
                                  ([2, 3, 4, 6, 2, 2, 2, 2, 2], (400, 42_063_395))):  # MinkUNet34
            self.assertEqual(layout_counts(cc.deltaflow_shapes(PLANES, num_layer)), counts, num_layer)
        self.assertEqual(layout_counts(cc.official_shapes()), (527, 4_603_059))

    def test_grids_the_engine_voxelizes_differently_are_real(self):
        # The refusals below rest on these: OpenSceneFlow truncates (min - max) / voxel in doubles, the
        # engine rounds (max - min) / voxel from float32 values.
        def cells(lo, hi, voxel):
            f = [float(np.float32(x)) for x in (lo, hi, voxel)]
            return abs(int((lo - hi) / voxel)), int(np.floor((f[1] - f[0]) / f[2] + 0.5))
        self.assertEqual(cells(-2.4, 2.4, 0.2), (23, 24))  # 4.8 / 0.2 is 23.999... in doubles
        self.assertEqual(cells(-38.4, 38.4, 0.2), (383, 384))  # and 76.8 / 0.2 383.999...
        self.assertEqual(cells(-2.0, 2.0, 0.15), (26, 27))  # not a whole number of voxels
        self.assertEqual(cells(-1.05, 1.05, 0.15), (14, 14))  # agreed, but under 16 cells in z
        self.assertEqual(cells(-3.0, 3.0, 0.3), (20, 20))
        self.assertEqual(cells(-38.4, 38.4, 0.15), (512, 512))
        self.assertEqual(cells(-3.0, 3.0, 0.15), (40, 40))

    def test_deltaflow_refusals_are_named(self):
        grid = dict(grid_feature_size=None, voxel_size=[0.2] * 3)
        cases = (
            (dict(decoder_option="deflow"), "decoder_option 'deflow' is not implemented (the engine runs 'default')"),
            (dict(planes=PLANES[:9]), "planes must be a list of 10 whole numbers"),
            (dict(planes=[32] + PLANES[1:]), "must start and end with 16"),
            (dict(planes=PLANES[:5] + [2048] + PLANES[6:]), "width outside 1..1024"),
            (dict(num_layer=[2, 2, 0, 2, 2, 2, 2, 2, 2]), "entry 2 is 0"),
            (dict(num_layer=[2] * 8), "num_layer must be a list of 9 whole numbers"),
            (dict(decay_factor=17.0), "decay_factor 17.0"),
            (dict(num_frames=11), "num_frames 11"),
            (dict(point_cloud_range=[-38.4, -38.4, -2.4, 38.4, 38.4, 2.4], **grid),
             "[383, 383, 23] cells as OpenSceneFlow truncates it but [384, 384, 24] as the engine rounds it"),
            (dict(point_cloud_range=[-38.4, -38.4, -2.0, 38.4, 38.4, 2.0], grid_feature_size=None),
             "[512, 512, 26] cells as OpenSceneFlow truncates it but [512, 512, 27]"),
            (dict(point_cloud_range=[-38.4, -38.4, -1.05, 38.4, 38.4, 1.05], grid_feature_size=None),
             "has 14 cells in z"),
            (dict(grid_feature_size=[512, 512, 32]), "grid_feature_size [512, 512, 32]"),
            (dict(voxel_size=[0.15, 0.15, 0.3]), "not cubic"),
            (dict(_target_="src.models.SSF"), "'src.models.SSF'", "supports Flow4D", "DeltaFlow"),
            (dict(_target_=None, name="fastflow3d"), "'fastflow3d'", "supports Flow4D"),
            (dict(_target_="src.models.Flow4D"), "name different models"),
        )
        for options, *needles in cases:
            with self.subTest(options=options):
                torch.save(deltaflow_checkpoint(**{**TINY, **options}), self.ckpt)
                r = self.convert("--force")
                self.assertEqual(r.returncode, 1, r.stdout)
                for needle in needles:
                    self.assertIn(needle, r.stderr)
                self.assertFalse(os.path.exists(self.out))

    def test_deltaflow_missing_and_extra_tensors_are_named(self):
        shortcut = "backbone.up3.1.0.downsample.0.weight"  # the first block of an up has a 1x1 shortcut
        for kwargs, needle in ((dict(drop=shortcut), shortcut),
                               (dict(extra="backbone.stage5.0.net.0.weight"), "backbone.stage5.0.net.0.weight"),
                               (dict(extra="flowdecoder.PPmodel_flow.6.weight"), "DeltaFlow layout")):
            with self.subTest(**kwargs):
                torch.save(deltaflow_checkpoint(**TINY, **kwargs), self.ckpt)
                r = self.convert("--force")
                self.assertEqual(r.returncode, 1, kwargs)
                self.assertIn(needle, r.stderr)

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
