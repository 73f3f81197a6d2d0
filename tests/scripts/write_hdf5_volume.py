#!/usr/bin/env python3
"""Writes an HDF5 volume with h5py (the way synchrotron and imaging software does) and, with
--ref, the same voxels as raw bytes in host byte order, x fastest (numpy C order of (z, y, x) or
(t, z, y, x)): the reference sokudo's extracted output must equal.

  write_hdf5_volume.py OUT.h5 --shape 33,129,257 --dtype u2 [--dataset /exchange/data]
      [--chunks 16,32,32] [--gzip 1] [--shuffle] [--szip] [--ref REF.raw] [--seed N]
      [--extra PATH:SHAPE:DTYPE ...] [--compound PATH] [--string PATH] [--no-main]
      [--raw-shape 2,1024,1024,1024 (a huge chunked dataset, never written)]
      [--fletcher32] [--userblock 512] [--fill V --sparse (only every third chunk written:
       the rest unallocated, read as the fill value)]
      [--lz4 [--lz4-block B] | --bitshuffle none|lz4 [--bitshuffle-block N] | --zstd LEVEL]
The plugin filters: --lz4 (32004) and --bitshuffle (32008) are written by libhdf5 through
Debian's plugins (hdf5-filter-plugin, bitshuffle), the writers everyone's files come from;
--zstd (32015), for which Debian has no plugin, is written chunk by chunk with
write_direct_chunk, each chunk one frame from numcodecs' Zstd.
"""
import argparse

import h5py
import numpy as np


def volume(shape, dtype, seed):
    rng = np.random.default_rng(seed)
    dt = np.dtype(dtype)
    if dt.kind == "f":
        a = rng.normal(0, 1000, size=shape)
    elif dt.kind == "b":  # h5py stores numpy bool as an HDF5 enum {FALSE, TRUE} of int8
        a = rng.integers(0, 1, size=shape, endpoint=True)
    else:
        info = np.iinfo(dt)
        a = rng.integers(info.min, info.max, size=shape, endpoint=True, dtype=dt.newbyteorder("="))
    a = a.astype(dt)
    flat = a.reshape(-1)
    flat[: min(flat.size, 70000)] = flat[0]  # a constant region, so some bricks classify as constant
    return a


PLUGIN = {}  # the plugin filter options of this run: compression and compression_opts


def create(f, path, data=None, shape=None, dtype=None, chunks=None, gzip=None, shuffle=False, szip=False,
           fletcher32=False, fill=None):
    kw = dict(PLUGIN)
    if fletcher32:
        kw["fletcher32"] = True
    if fill is not None:
        kw["fillvalue"] = fill
    if chunks:
        kw["chunks"] = chunks
    if gzip is not None:
        kw["compression"] = "gzip"
        kw["compression_opts"] = gzip
    if szip:
        kw["compression"] = "szip"
    if shuffle:
        kw["shuffle"] = True
    if data is not None:
        return f.create_dataset(path, data=data, **kw)
    return f.create_dataset(path, shape=shape, dtype=dtype, **kw)


def write_sparse(f, a, data, chunks):
    """Writes only every third chunk (in C order of chunk coordinates); the reference (data,
    modified in place) holds the fill value everywhere else, as HDF5 reads unallocated chunks."""
    d = create(f, a.dataset, shape=data.shape, dtype=data.dtype, chunks=chunks, gzip=a.gzip, shuffle=a.shuffle,
               fletcher32=a.fletcher32, fill=a.fill)
    grid = [range(0, n, c) for n, c in zip(data.shape, chunks)]
    fill = np.array(a.fill if a.fill is not None else 0).astype(data.dtype)
    for i, origin in enumerate(np.ndindex(*[len(g) for g in grid])):
        sl = tuple(slice(o * c, min(n, (o + 1) * c)) for o, c, n in zip(origin, chunks, data.shape))
        if i % 3 == 0:
            d[sl] = data[sl]
        else:
            data[sl] = fill


def write_fletcher32_first(f, a, data, chunks):
    """Fletcher-32 set before deflate (the low-level API: h5py's high level always puts the
    checksum last), so the checksum is taken of the raw chunk and sits inside the deflate stream."""
    dcpl = h5py.h5p.create(h5py.h5p.DATASET_CREATE)
    dcpl.set_chunk(chunks)
    dcpl.set_fletcher32()
    dcpl.set_deflate(1)
    space = h5py.h5s.create_simple(data.shape)
    lcpl = h5py.h5p.create(h5py.h5p.LINK_CREATE)
    lcpl.set_create_intermediate_group(True)
    ds = h5py.h5d.create(f.id, a.dataset.encode(), h5py.h5t.py_create(data.dtype), space, dcpl=dcpl, lcpl=lcpl)
    ds.write(h5py.h5s.ALL, h5py.h5s.ALL, np.ascontiguousarray(data))


def write_zstd(f, a, data, chunks, level):
    """Every chunk written as one zstd frame of its C-order bytes (edge chunks padded with zeros
    to the full chunk, as libhdf5 stores them)."""
    import numcodecs
    d = f.create_dataset(a.dataset, shape=data.shape, dtype=data.dtype, chunks=chunks, compression=32015,
                         compression_opts=(level,), allow_unknown_filter=True)
    codec = numcodecs.Zstd(level=level)
    for origin in np.ndindex(*[(n + c - 1) // c for n, c in zip(data.shape, chunks)]):
        sl = tuple(slice(o * c, min(n, (o + 1) * c)) for o, c, n in zip(origin, chunks, data.shape))
        block = np.zeros(chunks, dtype=data.dtype)
        block[tuple(slice(0, s.stop - s.start) for s in sl)] = data[sl]
        d.id.write_direct_chunk(tuple(o * c for o, c in zip(origin, chunks)), codec.encode(block.tobytes()))


def main():
    p = argparse.ArgumentParser()
    p.add_argument("out")
    p.add_argument("--shape", default="")
    p.add_argument("--dtype", default="u2")
    p.add_argument("--dataset", default="/exchange/data")
    p.add_argument("--chunks", default="")
    p.add_argument("--gzip", type=int)
    p.add_argument("--shuffle", action="store_true")
    p.add_argument("--szip", action="store_true")
    p.add_argument("--ref")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--extra", action="append", default=[])
    p.add_argument("--compound", action="append", default=[])
    p.add_argument("--string", action="append", default=[])
    p.add_argument("--no-main", action="store_true")
    p.add_argument("--unwritten", action="store_true", help="create the main dataset without writing data")
    p.add_argument("--fletcher32", action="store_true")
    p.add_argument("--userblock", type=int, default=0)
    p.add_argument("--fill", type=float)
    p.add_argument("--sparse", action="store_true")
    p.add_argument("--print-chunk", type=int, help="print 'offset size' of the main dataset's stored chunk N")
    p.add_argument("--lz4", action="store_true")
    p.add_argument("--lz4-block", type=int, default=0, help="bytes per LZ4 block (the plugin's default: 1 GiB)")
    p.add_argument("--bitshuffle", choices=["none", "lz4"])
    p.add_argument("--bitshuffle-block", type=int, default=0)
    p.add_argument("--zstd", type=int)
    p.add_argument("--fletcher32-first", action="store_true", help="fletcher32, then deflate (low-level API)")
    a = p.parse_args()
    if a.lz4:
        PLUGIN.update(compression=32004, compression_opts=(a.lz4_block,))
    if a.bitshuffle:
        PLUGIN.update(compression=32008, compression_opts=(a.bitshuffle_block, 2 if a.bitshuffle == "lz4" else 0))
    chunks = tuple(int(c) for c in a.chunks.split(",")) if a.chunks else None
    with h5py.File(a.out, "w", userblock_size=a.userblock) as f:
        if not a.no_main:
            shape = tuple(int(s) for s in a.shape.split(","))
            if a.unwritten:
                create(f, a.dataset, shape=shape, dtype=a.dtype, chunks=chunks, gzip=a.gzip)
            else:
                data = volume(shape, a.dtype, a.seed)
                if a.zstd is not None:
                    write_zstd(f, a, data, chunks, a.zstd)
                elif a.fletcher32_first:
                    write_fletcher32_first(f, a, data, chunks)
                elif a.sparse:
                    write_sparse(f, a, data, chunks)
                else:
                    create(f, a.dataset, data=data, chunks=chunks, gzip=a.gzip, shuffle=a.shuffle, szip=a.szip,
                           fletcher32=a.fletcher32, fill=a.fill)
                if a.ref:
                    data.astype(data.dtype.newbyteorder("=")).tofile(a.ref)
        for i, e in enumerate(a.extra):
            path, shape, dtype = e.split(":")
            shape = tuple(int(s) for s in shape.split(","))
            f.create_dataset(path, data=volume(shape, dtype, a.seed + 100 + i))
        for path in a.compound:
            ct = np.dtype([("a", "<i4"), ("b", "<f8")])
            f.create_dataset(path, data=np.zeros((4, 5, 6), dtype=ct))
        for path in a.string:
            f.create_dataset(path, data=np.array([[[b"ab"] * 3] * 3] * 3, dtype="S2"))
    if a.print_chunk is not None:
        with h5py.File(a.out, "r") as f:
            info = f[a.dataset].id.get_chunk_info(a.print_chunk)
            print(info.byte_offset, info.size)


if __name__ == "__main__":
    main()
