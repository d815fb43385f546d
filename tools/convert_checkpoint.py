#!/usr/bin/python3
"""Convert a Flow4D or DeltaFlow PyTorch Lightning checkpoint (.ckpt) into the .safetensors file flow4d-vk loads.

Needs only the Python standard library and numpy: torch, Lightning and omegaconf are not imported. The
checkpoint's pickle is read by a restricted unpickler that rebuilds tensors from the zip's raw storages
and OmegaConf configs as plain data, and refuses every pickled global that is not on its allow-list, so
a checkpoint cannot run code.

The model is OpenSceneFlow's cfg.model.target._target_ (or cfg.model.name): Flow4D (STDB-P blocks) or
DeltaFlow (its MinkUNet with the 'default' decoder); other models are refused by name. The hyper-parameters
(model, num_frames, voxel_size, point_cloud_range; Flow4D's block type; DeltaFlow's planes, num_layer,
decay_factor, decoder_option) go into the safetensors metadata, DeltaFlow's only where the engine
implements them and its grid is the one the engine voxelizes; every tensor is checked against the model's
layout and written as float32, the BatchNorm counters dropped.

    tools/convert_checkpoint.py flow4d_best.ckpt flow4d.safetensors
    tools/convert_checkpoint.py deltaflow_best.ckpt deltaflow.safetensors
"""
import _compat_pickle
import argparse
import json
import math
import os
import pickle
import struct
import sys
import zipfile

import numpy as np

FORMAT = "flow4d-vk/1"


class ConvertError(Exception):
    pass


# ---------------------------------------------------------------------------------------------------------
# The official tensor layout (docs/model.md sections 3 and 6), as the C++ loader also checks it.
ENCODER = [("STDB_1_1_1", 16, 16, 16, None), ("STDB_1_1_2", 16, 16, 32, (2, 2, 2, 1)),
           ("STDB_2_1_1", 32, 32, 32, None), ("STDB_2_1_2", 32, 32, 64, (2, 2, 2, 1)),
           ("STDB_3_1_1", 64, 64, 64, None), ("STDB_3_1_2", 64, 64, 64, (2, 2, 2, 1)),
           ("STDB_4_1_1", 64, 64, 64, None), ("STDB_4_1_2", 64, 64, 64, (2, 2, 1, 1)),
           ("STDB_5_1_1", 64, 64, 64, None), ("STDB_5_1_2", 64, 64, 64, None)]
DECODER = [("up_subm_5", 64, 64, (2, 2, 1, 1), ("STDB_4_2_1", 128, 128, 64)),
           ("up_subm_4", 64, 64, (2, 2, 2, 1), ("STDB_3_2_1", 128, 128, 64)),
           ("up_subm_3", 64, 64, (2, 2, 2, 1), ("STDB_2_2_1", 128, 64, 64)),
           ("up_subm_2", 64, 32, (2, 2, 2, 1), ("STDB_1_2_1", 64, 32, 16))]


def add_bn(s, prefix, n):
    """A BatchNorm's four [n] tensors and its num_batches_tracked counter (shape ())."""
    for leaf in ("weight", "bias", "running_mean", "running_var"):
        s[f"{prefix}.{leaf}"] = (n,)
    s[f"{prefix}.num_batches_tracked"] = ()


def add_vfe_and_head(s, vfe, head):
    """The voxel feature net and the point head, which Flow4D and DeltaFlow share under their own names."""
    s[f"{vfe}.pfn_layers.0.0.weight"] = (16, 9)
    add_bn(s, f"{vfe}.pfn_layers.0.1", 16)
    s[f"{head}.PPmodel_flow.0.weight"] = (32, 32)
    s[f"{head}.PPmodel_flow.0.bias"] = (32,)
    add_bn(s, f"{head}.PPmodel_flow.1", 32)
    s[f"{head}.PPmodel_flow.3.weight"] = (3, 32)
    s[f"{head}.PPmodel_flow.3.bias"] = (3,)


def official_shapes():
    """name -> shape of every tensor of Flow4D STDB-P, num_batches_tracked counters included (shape ())."""
    s = {}

    def block(name, i, m, o, pool):
        p = f"network_4D.{name}."
        s[p + "spatial_conv_1.weight"] = (m, 3, 3, 3, 1, i)
        s[p + "temporal_conv_1.weight"] = (m, 1, 1, 1, 3, i)
        s[p + "fusion_conv_1.weight"] = (m, 1, 1, 1, 1, 2 * m + i)
        s[p + "spatial_conv_2.weight"] = (m, 3, 3, 3, 1, m)
        s[p + "temporal_conv_2.weight"] = (m, 1, 1, 1, 3, m)
        s[p + "fusion_conv_2.weight"] = (o, 1, 1, 1, 1, 3 * m)
        for b in ("bn_s_1", "bn_t_1", "bn_fusion_1", "bn_s_2", "bn_t_2"):
            add_bn(s, p + b, m)
        add_bn(s, p + "bn_fusion_2", o)
        if pool:
            s[p + "pool.weight"] = (o,) + pool + (o,)

    for name, i, m, o, pool in ENCODER:
        block(name, i, m, o, pool)
    for up, cin, cout, stride, (name, i, m, o) in DECODER:
        s[f"network_4D.{up}.weight"] = (cout,) + stride + (cin,)
        block(name, i, m, o, None)
    add_vfe_and_head(s, "embedder_4D.feature_net", "pointhead_3D")
    return s


def deltaflow_shapes(planes, num_layer):
    """name -> shape of every tensor of DeltaFlow's MinkUNet with these widths (10) and blocks per stage (9),
    counters included: the layout src/model/graph_deltaflow.cpp walks (tests/deltaflow_test.cpp counts it).
    Sparse 3D conv weights are [out, k, k, k, in]."""
    P, s = planes, {}

    def conv_bn(p, k, i, o):
        s[f"{p}.net.0.weight"] = (o, k, k, k, i)
        add_bn(s, f"{p}.net.1", o)

    def residual(p, i, o):  # two 3x3x3 convs; a 1x1 conv with bias and BN on the shortcut when widths differ
        conv_bn(p, 3, i, o)
        s[f"{p}.net.3.weight"] = (o, 3, 3, 3, o)
        add_bn(s, f"{p}.net.4", o)
        if i != o:
            s[f"{p}.downsample.0.weight"] = (o, 1, 1, 1, i)
            s[f"{p}.downsample.0.bias"] = (o,)
            add_bn(s, f"{p}.downsample.1", o)

    s["backbone.conv_input.0.weight"] = (P[1], 3, 3, 3, P[0])
    add_bn(s, "backbone.conv_input.1", P[1])
    s["backbone.conv_input.3.weight"] = (P[1], 3, 3, 3, P[1])
    add_bn(s, "backbone.conv_input.4", P[1])
    for st in range(1, 5):  # a 2x2x2 stride-2 conv keeping the width, then the stage's residual blocks
        conv_bn(f"backbone.stage{st}.0", 2, P[st], P[st])
        for j in range(1, num_layer[st - 1] + 1):
            residual(f"backbone.stage{st}.{j}", P[st] if j == 1 else P[st + 1], P[st + 1])
    for u in range(1, 5):  # an inverse conv, then blocks on it joined with stage 4 - u's output (0: conv_input)
        w, skip = P[u + 5], P[5 - u]
        conv_bn(f"backbone.up{u}.0", 2, P[u + 4], w)  # P[5] out of stage 4, then the previous up's width
        for j in range(num_layer[u + 3]):
            residual(f"backbone.up{u}.1.{j}", w + skip if j == 0 else w, w)
    add_vfe_and_head(s, "pc2voxel.feature_net", "flowdecoder")
    return s


# ---------------------------------------------------------------------------------------------------------
# Restricted unpickling.
STORAGE_DTYPES = {
    "FloatStorage": np.float32, "DoubleStorage": np.float64, "HalfStorage": np.float16,
    "LongStorage": np.int64, "IntStorage": np.int32, "ShortStorage": np.int16, "CharStorage": np.int8,
    "ByteStorage": np.uint8, "BoolStorage": np.bool_,
}


class StorageType:
    def __init__(self, name):
        self.name = name


class Stub:
    """A stand-in for an allow-listed class (OmegaConf nodes and containers, Lightning's AttributeDict):
    it only records the state pickle gives it; nothing of the real class runs."""

    def __init__(self, *args, **kwargs):
        self._args = args

    def __setstate__(self, state):
        if isinstance(state, tuple) and len(state) == 2:  # (dict state, slots state)
            state = {**(state[0] or {}), **(state[1] or {})}
        self.__dict__.update(state if isinstance(state, dict) else {"_state": state})


class DictStub(dict):
    def __setstate__(self, state):
        if isinstance(state, dict):
            self.update(state)


def stub_class(qualname, base=Stub):
    return type(qualname.replace(".", "_"), (base,), {})


def rebuild_tensor_v2(storage, offset, size, stride, requires_grad=False, hooks=None, metadata=None):
    array = storage
    if not isinstance(array, np.ndarray):
        raise ConvertError("a tensor refers to something that is not a storage")
    size, stride = tuple(size), tuple(stride)
    if not size:
        if offset >= array.size:
            raise ConvertError("a scalar tensor lies past the end of its storage (corrupt checkpoint?)")
        return np.array(array[offset])
    need = offset + sum((n - 1) * s for n, s in zip(size, stride)) + 1
    if any(n == 0 for n in size):
        return np.zeros(size, array.dtype)
    if offset < 0 or need > array.size or any(s < 0 for s in stride):
        raise ConvertError("a tensor reaches past the end of its storage (corrupt checkpoint?)")
    view = np.lib.stride_tricks.as_strided(array[offset:], shape=size,
                                           strides=tuple(s * array.itemsize for s in stride))
    return np.ascontiguousarray(view)


def rebuild_parameter(data, requires_grad=False, hooks=None):
    return data


def ordered_dict(*args):
    from collections import OrderedDict
    return OrderedDict(*args)


def reconstruct(cls, base, state):  # copyreg._reconstructor, limited to our stubs
    if not (isinstance(cls, type) and issubclass(cls, (Stub, DictStub))):
        raise ConvertError("copyreg._reconstructor on a class that is not allow-listed")
    obj = cls()
    return obj


def codecs_encode(text, encoding="utf-8"):
    if not isinstance(text, str):
        raise ConvertError("_codecs.encode on something that is not text")
    return text.encode(encoding)


def numpy_scalar(dtype, data=None):
    return np.frombuffer(data, dtype=dtype)[0] if data is not None else dtype.type(0)


def numpy_reconstruct(cls, shape, dtype_code):
    return np.ndarray.__new__(np.ndarray, shape, np.dtype(dtype_code))


class Placeholder:
    def __init__(self, name):
        self.name = name

    def __repr__(self):
        return self.name


ALLOWED = {
    ("torch._utils", "_rebuild_tensor_v2"): rebuild_tensor_v2,
    ("torch._utils", "_rebuild_parameter"): rebuild_parameter,
    ("collections", "OrderedDict"): ordered_dict,
    ("collections", "defaultdict"): lambda *a: {},
    ("builtins", "dict"): dict, ("builtins", "list"): list, ("builtins", "tuple"): tuple,
    ("builtins", "set"): set, ("builtins", "frozenset"): frozenset, ("builtins", "int"): int,
    ("builtins", "float"): float, ("builtins", "str"): str, ("builtins", "bool"): bool,
    ("builtins", "object"): Stub, ("builtins", "slice"): slice, ("builtins", "complex"): complex,
    ("copyreg", "_reconstructor"): reconstruct,
    ("_codecs", "encode"): codecs_encode,
    ("typing", "Any"): Placeholder("typing.Any"),
    ("numpy", "dtype"): np.dtype,
    ("numpy.core.multiarray", "scalar"): numpy_scalar,
    ("numpy.core.multiarray", "_reconstruct"): numpy_reconstruct,
    ("numpy", "ndarray"): np.ndarray,
    ("pathlib", "PosixPath"): lambda *parts: "/".join(parts),
    ("pytorch_lightning.utilities.parsing", "AttributeDict"): stub_class("AttributeDict", DictStub),
    ("lightning.fabric.utilities.data", "AttributeDict"): stub_class("AttributeDict", DictStub),
}
for _cls in ("DictConfig", "ListConfig"):
    ALLOWED[(f"omegaconf.{_cls.lower()}", _cls)] = stub_class("omegaconf." + _cls)
for _cls in ("ContainerMetadata", "Metadata", "Node", "Container", "Box"):
    ALLOWED[("omegaconf.base", _cls)] = stub_class("omegaconf." + _cls)
for _cls in ("AnyNode", "StringNode", "IntegerNode", "FloatNode", "BooleanNode", "ValueNode", "EnumNode",
             "BytesNode", "PathNode", "InterpolationResultNode"):
    ALLOWED[("omegaconf.nodes", _cls)] = stub_class("omegaconf." + _cls)
for _name in STORAGE_DTYPES:
    ALLOWED[("torch", _name)] = StorageType(_name)


class RestrictedUnpickler(pickle.Unpickler):
    def __init__(self, file, zf, prefix):
        super().__init__(file)
        self.zf, self.prefix, self.storages = zf, prefix, {}

    def find_class(self, module, name):
        # Protocol 2 writes Python 2 names (__builtin__.long); map them as pickle itself does.
        if (module, name) in _compat_pickle.NAME_MAPPING:
            module, name = _compat_pickle.NAME_MAPPING[(module, name)]
        module = _compat_pickle.IMPORT_MAPPING.get(module, module)
        try:
            return ALLOWED[(module, name)]
        except KeyError:
            raise ConvertError(f"the checkpoint refers to '{module}.{name}', which is not on the converter's "
                               "allow-list; refusing to load it (a pickled checkpoint could run code this way)")

    def persistent_load(self, pid):
        if not isinstance(pid, tuple) or len(pid) < 5 or pid[0] != "storage":
            raise ConvertError(f"unexpected persistent id {pid!r} in the checkpoint")
        storage_type, key = pid[1], str(pid[2])
        if not isinstance(storage_type, StorageType):
            raise ConvertError(f"unsupported storage type {storage_type!r}")
        if key not in self.storages:
            path = f"{self.prefix}data/{key}"
            try:
                raw = self.zf.read(path)
            except KeyError:
                raise ConvertError(f"storage '{path}' is missing from the checkpoint (truncated file?)")
            dtype = np.dtype(STORAGE_DTYPES[storage_type.name])
            if len(raw) % dtype.itemsize:
                raise ConvertError(f"storage '{path}' is not a whole number of {dtype} values")
            self.storages[key] = np.frombuffer(raw, dtype=dtype)
        return self.storages[key]


def load_checkpoint(path):
    try:
        zf = zipfile.ZipFile(path)
    except zipfile.BadZipFile:
        raise ConvertError(f"'{path}' is not a torch zip checkpoint (legacy non-zip checkpoints: re-save with "
                           "torch >= 1.6)")
    except OSError as e:
        raise ConvertError(f"cannot open '{path}': {e.strerror}")
    with zf:
        pkls = [n for n in zf.namelist() if n.endswith("data.pkl")]
        if len(pkls) != 1:
            raise ConvertError(f"'{path}' has {len(pkls)} data.pkl entries, expected one")
        prefix = pkls[0][: -len("data.pkl")]
        import io
        try:
            return RestrictedUnpickler(io.BytesIO(zf.read(pkls[0])), zf, prefix).load()
        except ConvertError:
            raise
        except Exception as e:  # a malformed pickle
            raise ConvertError(f"cannot read the checkpoint's pickle: {type(e).__name__}: {e}")


def plain(obj):
    """OmegaConf stubs -> plain dicts, lists and values."""
    if isinstance(obj, DictStub) or isinstance(obj, dict):
        return {k: plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, Stub):
        d = obj.__dict__
        if "_content" in d:
            return plain(d["_content"])
        if "_val" in d:
            return plain(d["_val"])
        return {k: plain(v) for k, v in d.items() if not k.startswith("_")}
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


# ---------------------------------------------------------------------------------------------------------
# Which model a checkpoint holds, and its options.
# OpenSceneFlow's class (the last part of cfg.model.target._target_) and its cfg.model.name -> the engine's
# model name (src/model/graph.h), the one the metadata's `model` carries.
MODELS = {"Flow4D": "flow4d", "DeltaFlow": "deltaflow"}
SUPPORTED = ("Flow4D (_target_ 'src.models.Flow4D', name 'flow4d') and DeltaFlow (_target_ "
             "'src.models.DeltaFlow', name 'deltaflow')")
# What OpenSceneFlow's DeltaFlow class takes where its config lacks the key. Its shipped config sets
# decay_factor 0.4; a config without the key ran with the class's 1.0, so its weights were trained with 1.0.
DELTAFLOW_DEFAULTS = {"planes": [16, 32, 64, 128, 256, 256, 128, 64, 32, 16], "num_layer": [2] * 9,
                      "decay_factor": 1.0, "decoder_option": "default"}


def which_model(model):
    """The engine's name for the model of cfg.model: its _target_ decides, cfg.model.name where there is
    none; a config that names no model is read as Flow4D, as the converter always did."""
    target = model.get("target") if isinstance(model.get("target"), dict) else {}
    cls, name = target.get("_target_"), model.get("name")
    by_name = str(name).lower() if str(name).lower() in MODELS.values() else None
    if cls is not None:
        by_class = MODELS.get(str(cls).rsplit(".", 1)[-1])
        if by_class is None:
            raise ConvertError(f"the checkpoint holds OpenSceneFlow's '{cls}' model (cfg.model.target._target_), "
                               f"which the engine does not run; this converter supports {SUPPORTED}")
        if name is not None and by_name not in (None, by_class):
            raise ConvertError(f"cfg.model.target._target_ '{cls}' and cfg.model.name '{name}' name different "
                               "models; refusing to guess which the weights are")
        return by_class
    if name is None:
        return "flow4d"
    if by_name is None:
        raise ConvertError(f"the checkpoint holds a model named '{name}' (cfg.model.name), which the engine does "
                           f"not run; this converter supports {SUPPORTED}")
    return by_name


def whole_numbers(value, key, count):
    if not (isinstance(value, list) and len(value) == count
            and all(isinstance(v, int) and not isinstance(v, bool) for v in value)):
        raise ConvertError(f"{key} must be a list of {count} whole numbers, the checkpoint has {value!r}")
    return value


def deltaflow_options(target):
    """planes, num_layer, decay_factor and decoder_option from cfg.model.target, held to what the engine
    implements (src/model/graph_deltaflow.cpp checks the same when it loads the file)."""
    o = {k: target.get(k, v) for k, v in DELTAFLOW_DEFAULTS.items()}
    planes = whole_numbers(o["planes"], "planes", 10)
    num_layer = whole_numbers(o["num_layer"], "num_layer", 9)
    if planes[0] != 16 or planes[-1] != 16:  # the voxel feature net and the point head are 16 wide
        raise ConvertError(f"planes {planes} must start and end with 16 (the engine's voxel feature net and point "
                           "head are 16 wide)")
    if any(not 1 <= p <= 1024 for p in planes):
        raise ConvertError(f"planes {planes} has a width outside 1..1024 (the engine's range)")
    # The ninth entry is never read by the network; it is still held to a small whole number.
    for i, n in enumerate(num_layer):
        if not (1 if i < 8 else 0) <= n <= 16:
            raise ConvertError(f"num_layer {num_layer}: entry {i} is {n}, outside {1 if i < 8 else 0}..16 "
                               "(blocks per stage the engine runs)")
    decay = o["decay_factor"]
    if isinstance(decay, bool) or not isinstance(decay, (int, float)) or not math.isfinite(decay) \
            or not 0 <= decay <= 16:
        raise ConvertError(f"decay_factor {decay!r} is not a finite number in 0..16 (the engine's range)")
    if o["decoder_option"] != "default":
        raise ConvertError(f"decoder_option '{o['decoder_option']}' is not implemented (the engine runs 'default')")
    return {"planes": planes, "num_layer": num_layer, "decay_factor": float(decay), "decoder_option": "default"}


def rounded_cells(lo, hi, voxel):
    """Cells on one axis as the engine's voxelizer counts them (src/core/voxel_spec.cpp): the metadata's
    numbers as float32, their difference over the voxel in double, rounded half away from zero."""
    with np.errstate(over="ignore"):
        lo, hi, voxel = (float(np.float32(x)) for x in (lo, hi, voxel))
    if not all(math.isfinite(x) for x in (lo, hi, voxel)) or not (hi > lo and voxel > 0):
        return 0
    q = (hi - lo) / voxel
    return int(q) + (q - int(q) >= 0.5)


def deltaflow_grid(voxel, rng, stored):
    """The grid DeltaFlow's voxels lie on. OpenSceneFlow sizes it abs(int((min - max) / voxel)) in doubles,
    which truncates; the engine rounds. Where the two differ the model's voxels would not be the engine's,
    so the checkpoint is refused rather than run on a shifted grid."""
    if len(set(voxel)) != 1:
        raise ConvertError(f"voxel_size {voxel} is not cubic (the engine's voxels are)")
    if not all(math.isfinite(x) for x in voxel + rng) or not voxel[0] > 0:
        raise ConvertError(f"voxel_size {voxel} / point_cloud_range {rng} must be finite, the voxel positive")
    for a, axis in enumerate("xyz"):
        if not rng[a] < rng[a + 3]:
            raise ConvertError(f"point_cloud_range {rng} does not have min < max on the {axis} axis")
    truncated = [abs(int((rng[a] - rng[a + 3]) / voxel[a])) for a in range(3)]
    rounded = [rounded_cells(rng[a], rng[a + 3], voxel[a]) for a in range(3)]
    for a, axis in enumerate("xyz"):
        if not (1 <= truncated[a] <= 65536 and 1 <= rounded[a] <= 65536):
            raise ConvertError(f"point_cloud_range {rng} / voxel_size {voxel[0]} gives {truncated[a]} cells on the "
                               f"{axis} axis (1 to 65536 needed)")
        if truncated[a] != rounded[a]:
            raise ConvertError(f"point_cloud_range {rng} / voxel_size {voxel[0]} gives a grid of {truncated} cells "
                               f"as OpenSceneFlow truncates it but {rounded} as the engine rounds it ({axis} axis "
                               "differs): the voxels would not line up; refusing the checkpoint")
    if truncated[2] < 16:  # four stride-2 stages must leave the z axis at least one cell
        raise ConvertError(f"the grid {truncated} has {truncated[2]} cells in z; DeltaFlow's four halvings need 16")
    if stored is not None and whole_numbers(stored, "grid_feature_size", 3) != truncated:
        raise ConvertError(f"grid_feature_size {stored} in the checkpoint, but point_cloud_range {rng} / "
                           f"voxel_size {voxel[0]} give {truncated}")
    return truncated


def model_config(ckpt):
    hp = plain(ckpt.get("hyper_parameters", {}))
    cfg = hp.get("cfg", hp)
    model = cfg.get("model") if isinstance(cfg.get("model"), dict) else {}
    target = model.get("target") if isinstance(model.get("target"), dict) else {}
    name = which_model(model)

    def find(key):
        for where in (target, cfg, hp):
            if isinstance(where, dict) and key in where:
                return where[key]
        raise ConvertError(f"the checkpoint's hyper-parameters have no '{key}' (looked in cfg.model.target and cfg)")

    voxel = find("voxel_size")
    voxel = [float(v) for v in voxel] if isinstance(voxel, list) else [float(voxel)] * 3
    rng = [float(v) for v in find("point_cloud_range")]
    if len(rng) != 6 or len(voxel) != 3:
        raise ConvertError(f"point_cloud_range {rng} / voxel_size {voxel} have the wrong length")
    try:
        frames = int(find("num_frames"))
    except (TypeError, ValueError):
        raise ConvertError(f"num_frames {find('num_frames')!r} is not a whole number") from None
    if not 2 <= frames <= 10:
        raise ConvertError(f"num_frames {frames} is outside 2..10")
    out = {"model": name, "num_frames": frames, "voxel_size": voxel, "point_cloud_range": rng}
    if name == "deltaflow":
        out.update(deltaflow_options(target))
        out["grid"] = deltaflow_grid(voxel, rng, target.get("grid_feature_size"))
    return out


def compact(numbers):
    """[2,2,2]: a JSON list without spaces, as the metadata and messages write planes and num_layer."""
    return json.dumps(numbers, separators=(",", ":"))


def layout(cfg):
    """The tensors the model of cfg has, and the layout's name for messages."""
    if cfg["model"] == "deltaflow":
        return (deltaflow_shapes(cfg["planes"], cfg["num_layer"]),
                f"DeltaFlow layout (planes {compact(cfg['planes'])}, num_layer {compact(cfg['num_layer'])})")
    return official_shapes(), "Flow4D STDB-P layout"


def describe(cfg):
    """The model as the summary line names it."""
    if cfg["model"] == "deltaflow":
        return f"DeltaFlow (num_layer {compact(cfg['num_layer'])}, decay {cfg['decay_factor']:g})"
    return "Flow4D STDB-P"


def extract_weights(ckpt, cfg):
    sd = ckpt.get("state_dict") if isinstance(ckpt, dict) else None
    if not isinstance(sd, dict):
        raise ConvertError("the checkpoint has no state_dict (not a Lightning checkpoint?)")
    weights = {}
    for k, v in sd.items():
        if not isinstance(v, np.ndarray):
            raise ConvertError(f"state_dict entry '{k}' is not a tensor")
        weights[k[len("model."):] if k.startswith("model.") else k] = v
    shapes, name = layout(cfg)
    missing = sorted(set(shapes) - set(weights))
    extra = sorted(set(weights) - set(shapes))
    if missing:
        raise ConvertError(f"{len(missing)} tensor(s) missing from the checkpoint, e.g. '{missing[0]}'"
                           + (f" (all: {', '.join(missing)})" if len(missing) <= 8 else ""))
    if extra:
        raise ConvertError(f"{len(extra)} tensor(s) the {name} does not have, e.g. '{extra[0]}'"
                           + (f" (all: {', '.join(extra)})" if len(extra) <= 8 else ""))
    for k, shape in shapes.items():
        if tuple(weights[k].shape) != shape:
            raise ConvertError(f"tensor '{k}' has shape {list(weights[k].shape)}, expected {list(shape)}")
    return weights


def write_safetensors(path, tensors, metadata):
    header, offset, blobs = {"__metadata__": metadata}, 0, []
    for name in sorted(tensors):
        data = np.ascontiguousarray(tensors[name], dtype="<f4").tobytes()
        header[name] = {"dtype": "F32", "shape": list(tensors[name].shape), "data_offsets": [offset, offset + len(data)]}
        offset += len(data)
        blobs.append(data)
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * ((8 - (len(text) + 8) % 8) % 8)
    tmp = path + ".partial"
    with open(tmp, "wb") as f:
        f.write(struct.pack("<Q", len(text)))
        f.write(text)
        for b in blobs:
            f.write(b)
    os.replace(tmp, path)


def metadata_for(cfg, source):
    """What src/model/weights.cpp reads: the geometry and `model` always, Flow4D's block, DeltaFlow's options."""
    m = {"format": FORMAT, "num_frames": str(cfg["num_frames"]), "voxel_size": json.dumps(cfg["voxel_size"]),
         "point_cloud_range": json.dumps(cfg["point_cloud_range"])}
    if cfg["model"] == "deltaflow":
        m.update({"source": source, "model": "deltaflow", "planes": compact(cfg["planes"]),
                  "num_layer": compact(cfg["num_layer"]), "decay_factor": json.dumps(cfg["decay_factor"]),
                  "decoder_option": cfg["decoder_option"]})
    else:
        m.update({"block": "STDB-P", "source": source, "model": "flow4d"})
    return m


def convert(src, dst, force=False):
    if os.path.exists(dst) and not force:
        raise ConvertError(f"'{dst}' exists; pass --force to replace it")
    if os.path.abspath(src) == os.path.abspath(dst):
        raise ConvertError("the output would overwrite the checkpoint")
    ckpt = load_checkpoint(src)
    if not isinstance(ckpt, dict):
        raise ConvertError("the checkpoint is not a dict (not a Lightning checkpoint?)")
    cfg = model_config(ckpt)
    weights = extract_weights(ckpt, cfg)
    learned = {k: v for k, v in weights.items() if not k.endswith("num_batches_tracked")}
    for k, v in learned.items():
        if not np.issubdtype(v.dtype, np.floating):
            raise ConvertError(f"tensor '{k}' is {v.dtype}, expected floating point")
        if not np.all(np.isfinite(v)):
            raise ConvertError(f"tensor '{k}' has non-finite values")
        # What the engine's loader refuses as well (src/model/weights.cpp, implausible_value): no trained
        # model has them, and a file the engine would not load is better not written.
        if k.endswith("running_var") and np.any(v < 0):
            raise ConvertError(f"tensor '{k}' has a negative variance")
        if np.any(np.abs(v) > 1e6):
            raise ConvertError(f"tensor '{k}' has a value above 1e6 in magnitude")
    write_safetensors(dst, learned, metadata_for(cfg, os.path.basename(src)))
    params = sum(int(np.prod(v.shape)) for k, v in learned.items() if "running_" not in k)
    return cfg, len(weights), len(learned), params


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("checkpoint", help="PyTorch Lightning .ckpt (torch zip format)")
    ap.add_argument("output", help=".safetensors to write")
    ap.add_argument("--force", action="store_true", help="replace an existing output")
    a = ap.parse_args(argv)
    try:
        cfg, entries, written, params = convert(a.checkpoint, a.output, a.force)
    except ConvertError as e:
        print(f"convert_checkpoint: error: {e}", file=sys.stderr)
        return 1
    print(f"{a.output}: {describe(cfg)}, {written} tensors ({entries} checkpoint entries, counters dropped), "
          f"{params:,} learnable parameters; num_frames {cfg['num_frames']}, voxel {cfg['voxel_size']}, "
          f"range {cfg['point_cloud_range']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
