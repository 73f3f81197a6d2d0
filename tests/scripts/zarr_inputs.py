#!/usr/bin/env python3
"""Zarr arrays written by software that is not sokudo, for `sokudo volume` import tests.

    zarr_inputs.py v2 OUT [options]         python3-zarr (Zarr v2) array or OME-Zarr 0.4 group
    zarr_inputs.py v3sharded OUT [options]  a sharded Zarr v3 array (OME-Zarr 0.5 group with
                                            --ome) written here from the specification with
                                            numcodecs' Blosc / Zstd for the inner chunks

Options: --shape T,Z,Y,X or Z,Y,X (slowest first)  --chunks ...  --dtype <u2|>i2|<f4|...
         --compressor none|zstd|gzip|zlib|lz4|blosc-lz4|blosc-zstd-bitshuffle|blosc-blosclz
         --order C|F (v2)  --separator /|. (v2)  --shard ... (v3)  --fill V  --drop N (delete N chunks: they read as
         the fill value)  --ome (wrap as an OME-Zarr image: level 0 = the array, level 1 its
         2x2x2 subsample, scale 0.5,0.25,0.125 mm, translation 10,20,30)
Writes the store at OUT and the values every reader must see at OUT.raw: C order, slowest
axis first, little-endian, the array's own type (level 0; OUT.level1.raw for --ome).
"""
import argparse
import json
import os
import shutil

import numpy as np
from crc32c_reference import crc32c
from numcodecs import GZip, LZ4, Blosc, Zlib, Zstd


def compressor(name):
    return {"none": None, "zstd": Zstd(level=3), "gzip": GZip(level=1), "zlib": Zlib(level=1), "lz4": LZ4(),
            "blosc-lz4": Blosc(cname="lz4", clevel=5, shuffle=Blosc.SHUFFLE),
            "blosc-zstd-bitshuffle": Blosc(cname="zstd", clevel=3, shuffle=Blosc.BITSHUFFLE),
            "blosc-blosclz": Blosc(cname="blosclz", clevel=5, shuffle=Blosc.NOSHUFFLE)}[name]


def values(shape, dtype):
    """Smooth structure plus noise, so compressors have something to do; ints cover their range."""
    rng = np.random.default_rng(11)
    grids = np.meshgrid(*[np.linspace(0, 1, n) for n in shape], indexing="ij")
    smooth = np.sin(6 * grids[-1]) * np.cos(5 * grids[-2]) + grids[-3] if len(shape) >= 3 else grids[-1]
    v = smooth + 0.1 * rng.standard_normal(shape)
    dt = np.dtype(dtype)
    if dt.kind == "f":
        return v.astype(dt)
    info = np.iinfo(dt)
    lo, hi = max(info.min, -30000), min(info.max, 60000)
    return (lo + (v - v.min()) / (np.ptp(v) + 1e-9) * (hi - lo)).astype(dt)


def ints(s):
    return [int(x) for x in s.split(",")]


def chunk_keys(shape, chunks):
    grid = [(s + c - 1) // c for s, c in zip(shape, chunks)]
    return [tuple(i) for i in np.ndindex(*grid)]


def apply_drops(a, chunks, keys, fill):
    out = a.copy()
    for k in keys:
        sl = tuple(slice(i * c, (i + 1) * c) for i, c in zip(k, chunks))
        out[sl] = fill
    return out


def write_v2(out, a, args):
    import zarr
    chunks = ints(args.chunks)
    store = zarr.DirectoryStore(out, dimension_separator=args.separator)
    z = zarr.create(store=store, path="0" if args.ome else None, shape=a.shape, chunks=chunks, dtype=a.dtype,
                    compressor=compressor(args.compressor), order=args.order, fill_value=args.fill)
    z[...] = a
    keys = chunk_keys(a.shape, chunks)[1:1 + args.drop * 3:3]
    for k in keys:
        key = args.separator.join(str(i) for i in k)
        os.remove(os.path.join(out, "0" if args.ome else "", *key.split("/")))
    expect = apply_drops(a, chunks, keys, args.fill)
    if args.ome:
        sub = expect[(slice(None),) * (a.ndim - 3) + (slice(None, None, 2),) * 3]
        z1 = zarr.create(store=store, path="1", shape=sub.shape, chunks=chunks, dtype=a.dtype,
                         compressor=compressor(args.compressor), order=args.order, fill_value=args.fill)
        z1[...] = sub
        g = zarr.open_group(store=store, mode="a")
        g.attrs["multiscales"] = [ome_multiscale(a.ndim, "0.4")]
        sub.astype(sub.dtype.newbyteorder("<")).tofile(out + ".level1.raw")
    return expect


def ome_multiscale(ndim, version):
    axes = ([{"name": "t", "type": "time", "unit": "second"}] if ndim == 4 else []) + \
           [{"name": n, "type": "space", "unit": "millimeter"} for n in "zyx"]
    lead = [2.0] * (ndim - 3)
    ds = [{"path": str(lv), "coordinateTransformations": [
        {"type": "scale", "scale": lead + [0.5 * 2 ** lv, 0.25 * 2 ** lv, 0.125 * 2 ** lv]},
        {"type": "translation", "translation": [0.0] * (ndim - 3) + [10.0, 20.0, 30.0]}]} for lv in range(2)]
    m = {"name": "test", "axes": axes, "datasets": ds}
    if version == "0.4":
        m["version"] = "0.4"
    return m


def v3_codec_json(name):
    if name == "zstd":
        return {"name": "zstd", "configuration": {"level": 3, "checksum": False}}
    if name == "blosc-lz4":
        return {"name": "blosc", "configuration": {"cname": "lz4", "clevel": 5, "shuffle": "shuffle", "typesize": 2,
                                                   "blocksize": 0}}
    raise SystemExit("v3sharded: compressor %s not written here" % name)


def write_v3_array(out, a, chunks, shard, comp):
    """A sharded Zarr v3 array from the spec: inner chunks C order, index [bytes, crc32c] at the end."""
    os.makedirs(out, exist_ok=True)
    le = a.astype(a.dtype.newbyteorder("<"))
    meta = {"zarr_format": 3, "node_type": "array", "shape": list(a.shape), "data_type": str(np.dtype(a.dtype.str[1:])),
            "chunk_grid": {"name": "regular", "configuration": {"chunk_shape": shard}},
            "chunk_key_encoding": {"name": "default", "configuration": {"separator": "/"}},
            "fill_value": 0, "attributes": {},
            "codecs": [{"name": "sharding_indexed", "configuration": {
                "chunk_shape": chunks, "codecs": [{"name": "bytes", "configuration": {"endian": "little"}},
                                                  v3_codec_json(comp)],
                "index_codecs": [{"name": "bytes", "configuration": {"endian": "little"}}, {"name": "crc32c"}],
                "index_location": "end"}}]}
    meta["data_type"] = {"u1": "uint8", "i1": "int8", "u2": "uint16", "i2": "int16", "f4": "float32",
                         "f8": "float64"}[a.dtype.str[1:]]
    json.dump(meta, open(os.path.join(out, "zarr.json"), "w"))
    codec = compressor(comp)
    per = [s // c for s, c in zip(shard, chunks)]
    for sk in chunk_keys(a.shape, shard):
        body, index = b"", []
        for ik in np.ndindex(*per):
            base = [s * p * c + i * c for s, p, c, i in zip(sk, per, chunks, ik)]
            if any(b >= n for b, n in zip(base, a.shape)):
                index += [2 ** 64 - 1, 2 ** 64 - 1]
                continue
            block = np.zeros(chunks, dtype=le.dtype)
            part = le[tuple(slice(b, b + c) for b, c in zip(base, chunks))]
            block[tuple(slice(0, n) for n in part.shape)] = part
            enc = codec.encode(block.tobytes())
            index += [len(body), len(enc)]
            body += enc
        raw = np.array(index, dtype="<u8").tobytes()
        path = os.path.join(out, "c", *[str(i) for i in sk])
        os.makedirs(os.path.dirname(path), exist_ok=True)
        open(path, "wb").write(body + raw + crc32c(raw).to_bytes(4, "little"))


def write_v3(out, a, args):
    chunks, shard = ints(args.chunks), ints(args.shard)
    write_v3_array(os.path.join(out, "0") if args.ome else out, a, chunks, shard, args.compressor)
    if args.ome:
        sub = a[(slice(None),) * (a.ndim - 3) + (slice(None, None, 2),) * 3]
        write_v3_array(os.path.join(out, "1"), sub, chunks, shard, args.compressor)
        sub.astype(sub.dtype.newbyteorder("<")).tofile(out + ".level1.raw")
        group = {"zarr_format": 3, "node_type": "group",
                 "attributes": {"ome": {"version": "0.5", "multiscales": [ome_multiscale(a.ndim, "0.5")]}}}
        json.dump(group, open(os.path.join(out, "zarr.json"), "w"))
    return a


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("kind", choices=["v2", "v3sharded"])
    ap.add_argument("out")
    ap.add_argument("--shape", required=True)
    ap.add_argument("--chunks", required=True)
    ap.add_argument("--shard", default="")
    ap.add_argument("--dtype", default="<u2")
    ap.add_argument("--compressor", default="zstd")
    ap.add_argument("--order", default="C")
    ap.add_argument("--fill", type=float, default=0)
    ap.add_argument("--drop", type=int, default=0)
    ap.add_argument("--ome", action="store_true")
    ap.add_argument("--separator", default="/", help="v2 chunk key separator: / or . (python3-zarr's default)")
    args = ap.parse_args()
    shutil.rmtree(args.out, ignore_errors=True)
    a = values(ints(args.shape), args.dtype)
    expect = write_v2(args.out, a, args) if args.kind == "v2" else write_v3(args.out, a, args)
    expect.astype(expect.dtype.newbyteorder("<")).tofile(args.out + ".raw")
    print("zarr_inputs: wrote %s %s %s" % (args.out, list(a.shape), a.dtype))


if __name__ == "__main__":
    main()
