#!/usr/bin/env python3
"""Independent checks of `sokudo export` (OME-Zarr) against `sokudo extract`.

    zarr_reference.py check SOKUDO ARCHIVE EXPORT WORKDIR

Reads the export with an independent reader -- python3-zarr for Zarr v2, zarrita under node
(tests/js/zarr_dump.mjs) for Zarr v3 with sharding -- and checks, for every level:
  * the OME-NGFF multiscales: version, axes, units, scale and translation from the archive's
    spacing / origin (voxel-centre convention, level l voxels 2^l times larger);
  * the array's shape and data type (the stored type; f16 stores as float32);
  * every voxel: stored * scale + offset, rounded half-to-even and saturated to the source type,
    equals `sokudo extract --level l` exactly;
  * v3 only: every shard's index CRC-32C (computed here bit by bit, not by any library) and
    that every inner chunk lies inside its shard.
Prints "present N" (chunks holding data, over all levels) and exits 1 on the first mismatch.
"""
import json
import os
import subprocess
import sys

import numpy as np
from crc32c_reference import crc32c

DTYPES = {"u8": "<u1", "i8": "<i1", "u16": "<u2", "i16": "<i2", "u32": "<u4", "i32": "<i4",
          "u64": "<u8", "i64": "<i8", "f16": "<f2", "f32": "<f4", "f64": "<f8"}
UNITS = {"mm": "millimeter", "um": "micrometer", "nm": "nanometer", "m": "meter"}
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def fail(msg):
    print("zarr_reference: FAIL: " + msg)
    sys.exit(1)


def group_attributes(export, fmt):
    if fmt == 3:
        meta = json.load(open(os.path.join(export, "zarr.json")))
        if meta.get("zarr_format") != 3 or meta.get("node_type") != "group":
            fail("zarr.json is not a Zarr v3 group")
        ome = meta["attributes"]["ome"]
        if ome.get("version") != "0.5":
            fail("OME-NGFF version %r, expected 0.5" % ome.get("version"))
        return ome["multiscales"][0], meta["attributes"]["sokudo"]
    attrs = json.load(open(os.path.join(export, ".zattrs")))
    ms = attrs["multiscales"][0]
    if ms.get("version") != "0.4":
        fail("OME-NGFF version %r, expected 0.4" % ms.get("version"))
    return ms, attrs["sokudo"]


def voxel_steps(obj):
    a = np.array(obj["axes"], dtype=float) if obj.get("axes") else None  # columns, as info prints
    if a is None:
        return list(obj["spacing"])
    if np.count_nonzero(a - np.diag(np.diag(a))) == 0:
        return list(np.diag(a))
    return list(obj["spacing"])


def check_multiscales(ms, obj):
    t = obj["timesteps"] > 1
    names = [x["name"] for x in ms["axes"]]
    if names != (["t"] if t else []) + ["z", "y", "x"]:
        fail("axes %r" % names)
    unit = UNITS.get(obj["units"])
    for x in ms["axes"][-3:]:
        if x.get("unit") != unit or x["type"] != "space":
            fail("space axis %r, expected unit %r" % (x, unit))
    if len(ms["datasets"]) != obj["levels"]:
        fail("%d datasets for %d levels" % (len(ms["datasets"]), obj["levels"]))
    step = voxel_steps(obj)
    for lv, d in enumerate(ms["datasets"]):
        if d["path"] != str(lv):
            fail("dataset path %r" % d["path"])
        tr = {c["type"]: c for c in d["coordinateTransformations"]}
        want_s = [step[a] * 2 ** lv for a in (2, 1, 0)]
        want_t = [obj["origin"][a] + 0.5 * step[a] * 2 ** lv for a in (2, 1, 0)]
        if not np.allclose(tr["scale"]["scale"][-3:], want_s, rtol=1e-12, atol=0):
            fail("level %d scale %r, expected %r" % (lv, tr["scale"]["scale"], want_s))
        if not np.allclose(tr["translation"]["translation"][-3:], want_t, rtol=1e-12, atol=1e-12):
            fail("level %d translation %r, expected %r" % (lv, tr["translation"]["translation"], want_t))


def physical(stored, obj):
    src = np.dtype(DTYPES[obj["source_dtype"]])
    v = stored.astype(np.float64) * obj["scale"] + obj["offset"]
    if src.kind == "f":
        return v.astype(src)
    info = np.iinfo(src)
    return np.clip(np.rint(v), info.min, info.max).astype(src)


def shard_chunks(path, n_inner):
    data = open(path, "rb").read()
    n = 16 * n_inner + 4
    index = data[-n:]
    if crc32c(index[:-4]) != int.from_bytes(index[-4:], "little"):
        fail("%s: shard index CRC-32C mismatch" % path)
    pairs = np.frombuffer(index[:-4], dtype="<u8").reshape(-1, 2)
    present = pairs[:, 0] != np.uint64(2 ** 64 - 1)
    for off, nb in pairs[present]:
        if off + nb > len(data) - n:
            fail("%s: inner chunk [%d, +%d) outside the shard" % (path, off, nb))
    return int(present.sum())


def count_present(export, fmt, lv):
    top = os.path.join(export, str(lv))
    if fmt == 2:
        return sum(len([f for f in fs if not f.startswith(".")]) for _, _, fs in os.walk(top))
    meta = json.load(open(os.path.join(top, "zarr.json")))
    sh = meta["codecs"][0]["configuration"]
    inner = int(np.prod(np.array(meta["chunk_grid"]["configuration"]["chunk_shape"]) // np.array(sh["chunk_shape"])))
    total = 0
    for d, _, fs in os.walk(os.path.join(top, "c")):
        total += sum(shard_chunks(os.path.join(d, f), inner) for f in fs)
    return total


def load_levels(export, fmt, work):
    if fmt == 2:
        import zarr
        g = zarr.open_group(export, mode="r")
        return lambda lv: (g[str(lv)], str(g[str(lv)].dtype))
    out = os.path.join(work, "zarrita")
    subprocess.run(["node", os.path.join(ROOT, "js", "zarr_dump.mjs"), export, out], check=True)
    meta = json.load(open(os.path.join(out, "meta.json")))
    names = {"uint8": "uint8", "int8": "int8", "uint16": "uint16", "int16": "int16", "uint32": "uint32",
             "int32": "int32", "uint64": "uint64", "int64": "int64", "float32": "float32", "float64": "float64"}

    def level(lv):
        m = meta["levels"][lv]
        dt = np.dtype(names[m["dtype"]]).newbyteorder("<")
        return np.memmap(os.path.join(out, "%d.bin" % lv), dtype=dt, mode="r", shape=tuple(m["shape"])), names[m["dtype"]]
    return level


def compare_in_slabs(lv, arr, ref_all, obj, depth=32):
    """Voxel for voxel, 32 z-slices at a time (bounded memory on the 2 GiB benchmark volume)."""
    lead = arr.shape[:-3]
    for t in np.ndindex(*lead):
        for z0 in range(0, arr.shape[-3], depth):
            sl = t + (slice(z0, z0 + depth),)
            got, ref = physical(np.asarray(arr[sl]), obj), np.asarray(ref_all[sl])
            same = (got == ref) | (np.isnan(got) & np.isnan(ref)) if got.dtype.kind == "f" else got == ref
            if not same.all():
                bad = np.argwhere(~same)[0]
                where = list(t) + [int(bad[0]) + z0] + [int(b) for b in bad[1:]]
                fail("level %d voxel %r (t/z/y/x): zarr gives %r, extract %r" % (lv, where, got[tuple(bad)],
                                                                               ref[tuple(bad)]))


def main():
    if len(sys.argv) != 6 or sys.argv[1] != "check":
        print(__doc__)
        sys.exit(2)
    sokudo, archive, export, work = sys.argv[2:]
    info = json.loads(subprocess.run([sokudo, "info", archive, "--json"], check=True, capture_output=True).stdout)
    obj = [o for o in info["objects"] if o["kind"] == "volume"][0]
    fmt = 3 if os.path.exists(os.path.join(export, "zarr.json")) else 2
    ms, _ = group_attributes(export, fmt)
    check_multiscales(ms, obj)
    stored = "f32" if obj["stored_dtype"] == "f16" else obj["stored_dtype"]
    level = load_levels(export, fmt, work)
    present = 0
    for lv in range(obj["levels"]):
        arr, dt = level(lv)
        dims = obj["per_level"][lv]["dims"]
        want_shape = ([obj["timesteps"]] if obj["timesteps"] > 1 else []) + dims[::-1]
        if list(arr.shape) != want_shape:
            fail("level %d shape %r, expected %r" % (lv, list(arr.shape), want_shape))
        if np.dtype(dt) != np.dtype(DTYPES[stored]).newbyteorder("="):
            fail("level %d dtype %s, expected %s" % (lv, dt, stored))
        raw = os.path.join(work, "level%d.raw" % lv)
        subprocess.run([sokudo, "extract", archive, "-o", raw, "--level", str(lv)], check=True, capture_output=True)
        ref_all = np.memmap(raw, dtype=DTYPES[obj["source_dtype"]], mode="r", shape=tuple(arr.shape))
        compare_in_slabs(lv, arr, ref_all, obj)
        os.remove(raw)
        present += count_present(export, fmt, lv)
    print("present %d" % present)
    print("zarr_reference: OK, %d levels of %s equal sokudo extract (Zarr v%d)" % (obj["levels"], export, fmt))


if __name__ == "__main__":
    main()
