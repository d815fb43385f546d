#!/usr/bin/python3
"""Convert a Flow4D PyTorch Lightning checkpoint (.ckpt) into the .safetensors file flow4d-vk loads.

Needs only the Python standard library and numpy: torch, Lightning and omegaconf are not imported. The
checkpoint's pickle is read by a restricted unpickler that rebuilds tensors from the zip's raw storages
and OmegaConf configs as plain data, and refuses every pickled global that is not on its allow-list, so
a checkpoint cannot run code. The model's hyper-parameters (num_frames, voxel_size, point_cloud_range,
block type) go into the safetensors metadata; every tensor is checked against the official layout.

    tools/convert_checkpoint.py flow4d_best.ckpt flow4d.safetensors
"""
import _compat_pickle
import argparse
import json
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


def official_shapes():
    """name -> shape of every tensor, num_batches_tracked counters included (shape ())."""
    s = {}

    def bn(prefix, n):
        for leaf in ("weight", "bias", "running_mean", "running_var"):
            s[f"{prefix}.{leaf}"] = (n,)
        s[f"{prefix}.num_batches_tracked"] = ()

    def block(name, i, m, o, pool):
        p = f"network_4D.{name}."
        s[p + "spatial_conv_1.weight"] = (m, 3, 3, 3, 1, i)
        s[p + "temporal_conv_1.weight"] = (m, 1, 1, 1, 3, i)
        s[p + "fusion_conv_1.weight"] = (m, 1, 1, 1, 1, 2 * m + i)
        s[p + "spatial_conv_2.weight"] = (m, 3, 3, 3, 1, m)
        s[p + "temporal_conv_2.weight"] = (m, 1, 1, 1, 3, m)
        s[p + "fusion_conv_2.weight"] = (o, 1, 1, 1, 1, 3 * m)
        for b in ("bn_s_1", "bn_t_1", "bn_fusion_1", "bn_s_2", "bn_t_2"):
            bn(p + b, m)
        bn(p + "bn_fusion_2", o)
        if pool:
            s[p + "pool.weight"] = (o,) + pool + (o,)

    for name, i, m, o, pool in ENCODER:
        block(name, i, m, o, pool)
    for up, cin, cout, stride, (name, i, m, o) in DECODER:
        s[f"network_4D.{up}.weight"] = (cout,) + stride + (cin,)
        block(name, i, m, o, None)
    s["embedder_4D.feature_net.pfn_layers.0.0.weight"] = (16, 9)
    bn("embedder_4D.feature_net.pfn_layers.0.1", 16)
    s["pointhead_3D.PPmodel_flow.0.weight"] = (32, 32)
    s["pointhead_3D.PPmodel_flow.0.bias"] = (32,)
    bn("pointhead_3D.PPmodel_flow.1", 32)
    s["pointhead_3D.PPmodel_flow.3.weight"] = (3, 32)
    s["pointhead_3D.PPmodel_flow.3.bias"] = (3,)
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


def model_config(ckpt):
    hp = plain(ckpt.get("hyper_parameters", {}))
    cfg = hp.get("cfg", hp)
    target = (cfg.get("model") or {}).get("target") or {}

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
    frames = int(find("num_frames"))
    if not 2 <= frames <= 10:
        raise ConvertError(f"num_frames {frames} is outside 2..10")
    return {"num_frames": frames, "voxel_size": voxel, "point_cloud_range": rng}


def extract_weights(ckpt):
    sd = ckpt.get("state_dict") if isinstance(ckpt, dict) else None
    if not isinstance(sd, dict):
        raise ConvertError("the checkpoint has no state_dict (not a Lightning checkpoint?)")
    weights = {}
    for k, v in sd.items():
        if not isinstance(v, np.ndarray):
            raise ConvertError(f"state_dict entry '{k}' is not a tensor")
        weights[k[len("model."):] if k.startswith("model.") else k] = v
    shapes = official_shapes()
    missing = sorted(set(shapes) - set(weights))
    extra = sorted(set(weights) - set(shapes))
    if missing:
        raise ConvertError(f"{len(missing)} tensor(s) missing from the checkpoint, e.g. '{missing[0]}'"
                           + (f" (all: {', '.join(missing)})" if len(missing) <= 8 else ""))
    if extra:
        raise ConvertError(f"{len(extra)} tensor(s) the Flow4D STDB-P layout does not have, e.g. '{extra[0]}'"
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


def convert(src, dst, force=False):
    if os.path.exists(dst) and not force:
        raise ConvertError(f"'{dst}' exists; pass --force to replace it")
    if os.path.abspath(src) == os.path.abspath(dst):
        raise ConvertError("the output would overwrite the checkpoint")
    ckpt = load_checkpoint(src)
    if not isinstance(ckpt, dict):
        raise ConvertError("the checkpoint is not a dict (not a Lightning checkpoint?)")
    cfg = model_config(ckpt)
    weights = extract_weights(ckpt)
    learned = {k: v for k, v in weights.items() if not k.endswith("num_batches_tracked")}
    for k, v in learned.items():
        if not np.issubdtype(v.dtype, np.floating):
            raise ConvertError(f"tensor '{k}' is {v.dtype}, expected floating point")
        if not np.all(np.isfinite(v)):
            raise ConvertError(f"tensor '{k}' has non-finite values")
    metadata = {"format": FORMAT, "num_frames": str(cfg["num_frames"]), "voxel_size": json.dumps(cfg["voxel_size"]),
                "point_cloud_range": json.dumps(cfg["point_cloud_range"]), "block": "STDB-P",
                "source": os.path.basename(src)}
    write_safetensors(dst, learned, metadata)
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
    print(f"{a.output}: {written} tensors ({entries} checkpoint entries, counters dropped), {params:,} learnable "
          f"parameters; num_frames {cfg['num_frames']}, voxel {cfg['voxel_size']}, range {cfg['point_cloud_range']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
