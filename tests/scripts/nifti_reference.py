#!/usr/bin/python3
"""NIfTI inputs and references written and read by nibabel, for tests/formats/test_nifti_io.cpp.

  write OUT --dtype D --shape X,Y,Z[,T] [--version 1|2] [--endian <|>] [--scaled] [--seed N]
        [--spacing X,Y,Z[,T]] [--origin X,Y,Z]
      Random data of numpy dtype D (e.g. u1, >i2, f4) saved by nibabel. --scaled saves float data
      into integer D, so nibabel picks scl_slope / scl_inter itself (as real writers do).
      OUT ending in .hdr writes a header/image pair (OUT and its .img).
  check SRC OUT RAW DTYPE
      OUT (written by sokudo extract) has SRC's shape, on-disk dtype, raw (unscaled) values,
      get_fdata() values, voxel sizes and time step; and RAW (extract to .raw, dtype DTYPE,
      x fastest, then y, z, t) equals SRC's get_fdata(): exactly for integer DTYPE, within
      the float rounding of DTYPE otherwise.
  describe SRC
      One line: header class, shape, dtype, slope, inter.
Exit status 0 on success; 1 with the reason on stderr otherwise.
"""
import sys

import nibabel as nib
import numpy as np


def fail(msg):
    sys.stderr.write(msg + "\n")
    sys.exit(1)


def parse_list(s, kind=float):
    return [kind(v) for v in s.split(",")]


def opt(args, name, default=None):
    if name in args:
        i = args.index(name)
        return args[i + 1]
    return default


def write(args):
    out = args[0]
    dtype = np.dtype(opt(args, "--dtype", "u1"))
    shape = tuple(parse_list(opt(args, "--shape", "4,4,4"), int))
    version = int(opt(args, "--version", "1"))
    seed = int(opt(args, "--seed", "1"))
    scaled = "--scaled" in args
    spacing = parse_list(opt(args, "--spacing", "1.5,0.75,2,2.5"))
    origin = parse_list(opt(args, "--origin", "-10,20,5.5"))
    rng = np.random.default_rng(seed)
    n = int(np.prod(shape))
    if scaled:
        data = rng.normal(3.0e5, 1.0e5, n).reshape(shape, order="F")
    elif dtype.kind == "f":
        data = rng.normal(0.0, 1000.0, n).astype(dtype).reshape(shape, order="F")
    else:
        info = np.iinfo(dtype)
        lo, hi = max(int(info.min), -(2**62)), min(int(info.max), 2**62)
        data = rng.integers(lo, hi, n, dtype=np.int64 if info.min < 0 else np.uint64, endpoint=True)
        data = data.astype(dtype).reshape(shape, order="F")
        # A constant run so some bricks classify as constant.
        data.reshape(-1, order="F")[: min(n, 70000)] = data.reshape(-1, order="F")[0]
    affine = np.diag(spacing[:3] + [1.0])
    affine[:3, 3] = origin
    if out.endswith(".hdr"):  # a header/image pair: OUT and OUT with .img
        cls = nib.Nifti1Pair if version == 1 else nib.Nifti2Pair
        hdr_cls = nib.nifti1.Nifti1PairHeader if version == 1 else nib.nifti2.Nifti2PairHeader
    else:
        cls = nib.Nifti1Image if version == 1 else nib.Nifti2Image
        hdr_cls = nib.Nifti1Header if version == 1 else nib.Nifti2Header
    hdr = hdr_cls(endianness=dtype.byteorder if dtype.byteorder in "<>" else "<")
    hdr.set_data_dtype(dtype)
    img = cls(data, affine, header=hdr)
    zooms = list(spacing[: len(shape)])
    img.header.set_zooms(zooms)
    img.header.set_xyzt_units("mm", "sec")
    img.to_filename(out)
    back = nib.load(out)
    if scaled:
        # nibabel moves the scaling from the loaded header into the array proxy.
        s = back.dataobj.slope
        if s == 1.0:
            fail("%s: nibabel chose no scaling" % out)
    if back.get_data_dtype() != dtype:
        fail("%s: saved as %s, not %s" % (out, back.get_data_dtype(), dtype))


def unscaled(img):
    return np.asanyarray(img.dataobj.get_unscaled())


def compare(src, out):
    if src.shape != out.shape:
        fail("shape %s != %s" % (out.shape, src.shape))
    if src.get_data_dtype().newbyteorder("=") != out.get_data_dtype().newbyteorder("="):
        fail("dtype %s != %s" % (out.get_data_dtype(), src.get_data_dtype()))
    a, b = unscaled(src), unscaled(out)
    if not np.array_equal(a, b):
        bad = np.argwhere(a != b)
        fail("raw values differ at %d voxels, first %s: %s vs %s" % (len(bad), bad[0], b[tuple(bad[0])], a[tuple(bad[0])]))
    del a, b
    if not np.array_equal(src.get_fdata(), out.get_fdata(), equal_nan=True):
        fail("get_fdata differs by up to %g" % np.nanmax(np.abs(src.get_fdata() - out.get_fdata())))
    out.uncache()
    za, zb = src.header.get_zooms(), out.header.get_zooms()
    if not np.allclose(za[:3], zb[:3], rtol=1e-6):
        fail("voxel sizes %s != %s" % (zb, za))
    if len(src.shape) == 4 and src.shape[3] > 1 and not np.isclose(za[3], zb[3], rtol=1e-6):
        fail("time step %s != %s" % (zb[3], za[3]))


def compare_raw(src, path, dtype):
    dtype = np.dtype(dtype)
    raw = np.fromfile(path, dtype=dtype)
    if raw.size != int(np.prod(src.shape)):
        fail("raw has %d values, source %d" % (raw.size, int(np.prod(src.shape))))
    raw = raw.reshape(src.shape, order="F")
    ref = src.get_fdata()  # cached by nibabel: computed once per image
    if dtype.kind in "iu":
        if not np.array_equal(raw, ref):
            fail("raw differs from get_fdata() (max %g)" % np.max(np.abs(raw - ref)))
    else:
        err = np.abs(raw.astype(np.float64) - ref)
        tol = np.abs(ref) * np.finfo(dtype).eps + np.finfo(dtype).tiny
        if np.any(err > tol):
            i = np.argmax(err - tol)
            fail("raw differs from get_fdata() beyond %s rounding: %g vs %g" % (dtype, raw.flat[i], ref.flat[i]))


def check(args):
    src = nib.load(args[0])
    compare(src, nib.load(args[1]))
    compare_raw(src, args[2], args[3])
    print("ok")


def describe(args):
    img = nib.load(args[0])
    print(type(img.header).__name__, img.shape, img.get_data_dtype().str, img.dataobj.slope, img.dataobj.inter)


def main():
    if len(sys.argv) < 3:
        fail(__doc__)
    cmd, args = sys.argv[1], sys.argv[2:]
    {"write": write, "check": check, "describe": describe}.get(
        cmd, lambda a: fail("unknown command " + cmd))(args)


if __name__ == "__main__":
    main()
