#!/usr/bin/env python3
"""Seeds of the zarr fuzz target (tests/fuzz/fuzz_zarr.cpp) in tests/fuzz/zarr/: array metadata
of both versions, OME-NGFF attributes, chunks made by numcodecs (blosc, zstd, gzip, zlib, lz4,
zstd + crc32c) and a shard index. Called by make_seeds.sh."""
import json
import os
import sys

import numpy as np
from numcodecs import LZ4, Blosc, GZip, Zlib, Zstd

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "scripts"))
from crc32c_reference import crc32c  # noqa: E402

D = os.path.join(os.path.dirname(os.path.abspath(__file__)), "zarr")


def w(name, b):
    os.makedirs(D, exist_ok=True)
    open(os.path.join(D, name), "wb").write(b)


def main():
    w("zarray.bin", b"\x00" + json.dumps({
        "zarr_format": 2, "shape": [20, 30, 40], "chunks": [8, 30, 40], "dtype": ">i2",
        "compressor": {"id": "blosc", "cname": "lz4"}, "fill_value": "NaN", "order": "F", "filters": None,
        "dimension_separator": "/"}).encode())
    inner = [{"name": "transpose", "configuration": {"order": [2, 1, 0]}},
             {"name": "bytes", "configuration": {"endian": "little"}}, {"name": "zstd", "configuration": {"level": 1}}]
    w("zarr-json-sharded.bin", b"\x01" + json.dumps({
        "zarr_format": 3, "node_type": "array", "shape": [62, 128, 128], "data_type": "uint16",
        "chunk_grid": {"name": "regular", "configuration": {"chunk_shape": [64, 128, 128]}},
        "chunk_key_encoding": {"name": "default", "configuration": {"separator": "/"}}, "fill_value": 0,
        "codecs": [{"name": "sharding_indexed", "configuration": {
            "chunk_shape": [32, 32, 64], "codecs": inner,
            "index_codecs": [{"name": "bytes", "configuration": {"endian": "little"}}, {"name": "crc32c"}],
            "index_location": "start"}}]}).encode())
    w("ome-attrs.bin", b"\x02" + json.dumps({"ome": {"version": "0.5", "multiscales": [{
        "axes": [{"name": "t", "type": "time", "unit": "second"}, {"name": "z", "type": "space", "unit": "millimeter"},
                 "y", "x"],
        "coordinateTransformations": [{"type": "scale", "scale": [1, 2, 2, 2]}],
        "datasets": [{"path": "0", "coordinateTransformations": [
            {"type": "scale", "scale": [1, 0.5, 0.5, 0.5]}, {"type": "translation", "translation": [0, 1, 2, 3]}]}]}]}})
      .encode())
    a = (np.arange(2048) % 251).astype("<u2").tobytes()  # 4 KiB: chunk size byte 3
    for i, (name, codec) in enumerate([("blosc", Blosc(cname="zstd", shuffle=Blosc.BITSHUFFLE)), ("zstd", Zstd(1)),
                                       ("gzip", GZip(1)), ("zlib", Zlib(1)), ("lz4", LZ4())]):
        w("chunk-%s.bin" % name, bytes([3, i | (1 << 4), 3]) + codec.encode(a))
    z = Zstd(1).encode(a)
    w("chunk-zstd-crc32c.bin", bytes([3, 5 | (1 << 4), 3]) + z + crc32c(z).to_bytes(4, "little"))
    idx = np.array([0, 100, 2**64 - 1, 2**64 - 1, 100, 50], dtype="<u8").tobytes()
    w("shard-index.bin", bytes([4, 3]) + idx + crc32c(idx).to_bytes(4, "little"))


if __name__ == "__main__":
    main()
