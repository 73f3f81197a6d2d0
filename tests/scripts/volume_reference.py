#!/usr/bin/env python3
"""Independent numpy references for the volume tests.

  maxerr A.raw DTYPE_A B.raw DTYPE_B         -> prints max |A - B| (float64), NaN-free values only
  lod FILTER DTYPE X,Y,Z L0.raw L1.raw ...   -> checks each level is the mean/max of its 2x2x2
                                                children in the previous level; prints "ok" or the
                                                first mismatch and exits 1
"""
import sys
import numpy as np

DT = {"u8": "<u1", "i8": "<i1", "u16": "<u2", "i16": "<i2", "u32": "<u4", "i32": "<i4",
      "u64": "<u8", "i64": "<i8", "f32": "<f4", "f64": "<f8"}


def maxerr(a, ta, b, tb):
    x = np.fromfile(a, dtype=DT[ta]).astype(np.float64)
    y = np.fromfile(b, dtype=DT[tb]).astype(np.float64)
    assert x.shape == y.shape, (x.shape, y.shape)
    ok = np.isfinite(x) & np.isfinite(y)
    print(repr(float(np.max(np.abs(x[ok] - y[ok]))) if ok.any() else 0.0))


def reduce(prev, filt):
    z, y, x = prev.shape
    pz, py, px = (-z) % 2, (-y) % 2, (-x) % 2
    # Pad with NaN so missing children (odd dims) are ignored by nanmean / nanmax.
    p = np.pad(prev.astype(np.float64), ((0, pz), (0, py), (0, px)), constant_values=np.nan)
    blocks = p.reshape(p.shape[0] // 2, 2, p.shape[1] // 2, 2, p.shape[2] // 2, 2)
    blocks = blocks.transpose(0, 2, 4, 1, 3, 5).reshape(p.shape[0] // 2, p.shape[1] // 2, p.shape[2] // 2, 8)
    return np.nanmean(blocks, axis=3) if filt == "mean" else np.nanmax(blocks, axis=3)


def lod(filt, dtype, dims, files):
    x, y, z = (int(v) for v in dims.split(","))
    levels = [np.fromfile(f, dtype=DT[dtype]) for f in files]
    shape = (z, y, x)
    prev = levels[0].reshape(shape)
    for k, data in enumerate(levels[1:], start=1):
        shape = tuple((s + 1) // 2 for s in shape)
        got = data.reshape(shape)
        ref = reduce(prev, filt)
        if np.dtype(DT[dtype]).kind in "iu":
            info = np.iinfo(DT[dtype])
            ref = np.clip(np.round(ref), info.min, info.max)  # round half to even, like the converter
            bad = got.astype(np.float64) != ref
        else:
            ref = ref.astype(DT[dtype]).astype(np.float64)
            bad = np.abs(got.astype(np.float64) - ref) > 1e-6 * np.maximum(1.0, np.abs(ref))
        if bad.any():
            i = np.argwhere(bad)[0]
            print("level %d mismatch at z,y,x=%s: got %r expected %r" % (k, tuple(i), got[tuple(i)], ref[tuple(i)]))
            sys.exit(1)
        prev = got
    print("ok")


if __name__ == "__main__":
    if sys.argv[1] == "maxerr":
        maxerr(*sys.argv[2:6])
    elif sys.argv[1] == "lod":
        lod(sys.argv[2], sys.argv[3], sys.argv[4], sys.argv[5:])
    else:
        sys.exit("unknown mode")
