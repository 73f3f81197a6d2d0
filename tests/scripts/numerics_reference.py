#!/usr/bin/python3
"""Independent references for the numerical stress tests of the player (numpy, double precision).

  numerics_reference.py transmittance PNG DEPTH ALPHA R G B TOL
        every pixel of a DVR image of a homogeneous slab DEPTH voxels deep, whose LUT gives colour
        (R, G, B) and opacity ALPHA per voxel, against the analytic emission-absorption result:
        rgb = colour * (1 - (1 - ALPHA)^DEPTH), a = 1 - (1 - ALPHA)^DEPTH, within TOL grey levels
  numerics_reference.py sparse-mip PNG X0 Y0 W H ZOOMSCALE BOXES
        a +z ortho MIP of a volume that is zero except inside BOXES ("x0,y0,z0,x1,y1,z1,value;...")
        rendered over the voxel window [X0, X0 + W) x [Y0, Y0 + H) at ZOOMSCALE pixels per voxel:
        pixels whose centre lies half a voxel or more inside or outside every box's x-y footprint
        (so bilinear filtering sees only that box's voxels) must be exactly the largest value of
        the boxes they are inside (as 255 * value / max value), or 0; prints the counts and the
        cracks (pixels darker than the boxes they are inside)
  numerics_reference.py solid-interior PNG ERODE MINPIXELS
        an image of one constant feature (a MIP of a plate of one value, window LO at 0 and HI at
        that value): every pixel farther than ERODE pixels from the background (value 0) must be
        exactly 255, and there must be at least MINPIXELS of them; a crack between bricks or a
        sample position off by more than the plate allows shows as a darker pixel inside
  numerics_reference.py nifti-scaled OUT.nii DTYPE SLOPE INTER
        a NIfTI-2 file (double scl_slope / scl_inter) of 70 x 40 x 33 integers of numpy DTYPE
        covering its full range (both extremes included), written by nibabel; the scaling is then
        set in the header bytes, because nibabel chooses its own scaling on save
  numerics_reference.py nifti-scaled-check SRC.nii OUT.nii RAW RAWDTYPE BOUND
        OUT (sokudo extract to .nii) holds SRC's integers and scaling, so nibabel's get_fdata()
        agrees exactly; RAW (extract to .raw in RAWDTYPE, x fastest) is within BOUND plus half
        a RAWDTYPE step of SRC's get_fdata() (double), where that is finite in RAWDTYPE, and
        +-Inf where the scaled value overflows it; prints the largest error found
  numerics_reference.py long-volume OUT.raw X Y Z
        a u8 volume (x fastest) that is zero except for a few boxes spread along y: a one-voxel
        wall near the far end, boxes across brick borders, one near the start
  numerics_reference.py mip-y RAW X Y Z PNG FLIPX
        an orthographic MIP along y (PNG rows are z, columns x, mirrored when FLIPX is 1) equals
        numpy's max over y exactly at every pixel (pixel centres on voxel centres)
Prints a one-line summary; exit status 0 on success, 1 on mismatch.
"""
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from player_images import read_png  # noqa: E402


def transmittance(png, depth, alpha, colour, tol):
    img = read_png(png).astype(np.float64)
    t = (1.0 - alpha) ** depth
    want = np.array([c * (1.0 - t) for c in colour] + [1.0 - t]) * 255.0
    d = np.abs(img - want[None, None, :])
    print("transmittance T=%.6f want=%s max_diff=%.3f levels mean_diff=%.3f" %
          (t, np.round(want, 3).tolist(), d.max(), d.mean()))
    return 0 if d.max() <= tol else 1


def sparse_mip(png, x0, y0, w, h, scale, boxes):
    img = read_png(png)[:, :, 0].astype(np.float64)
    if img.shape != (h * scale, w * scale):
        print("shape", img.shape, "!= expected", (h * scale, w * scale))
        return 1
    vmax = max(b[6] for b in boxes)
    # Pixel centres in voxel coordinates of the level-0 volume.
    px = x0 + (np.arange(w * scale) + 0.5) / scale
    py = y0 + (np.arange(h * scale) + 0.5) / scale
    X, Y = np.meshgrid(px, py)
    want = np.zeros(img.shape)
    inside = np.zeros(img.shape, dtype=bool)
    ambiguous = np.zeros(img.shape, dtype=bool)  # within half a voxel of a footprint's edge
    for b in boxes:
        bx0, by0, _, bx1, by1, _, v = b
        inner = (X >= bx0 + 0.5) & (X <= bx1 - 0.5) & (Y >= by0 + 0.5) & (Y <= by1 - 0.5)
        near = (X > bx0 - 0.5) & (X < bx1 + 0.5) & (Y > by0 - 0.5) & (Y < by1 + 0.5)
        want = np.where(inner, np.maximum(want, np.round(255.0 * v / vmax)), want)
        inside |= inner
        ambiguous |= near & ~inner
    checked = ~ambiguous
    d = np.abs(img - want)[checked]
    cracks = int(((img < want) & checked & inside).sum())
    print("sparse-mip checked=%d inside=%d max_diff=%d cracks=%d" %
          (int(checked.sum()), int((checked & inside).sum()), int(d.max()) if d.size else 0, cracks))
    return 0 if d.size and d.max() == 0 and (checked & inside).sum() > 0 else 1


def solid_interior(png, erode, min_pixels):
    img = read_png(png)[:, :, 0].astype(np.int64)
    h, w = img.shape
    inner = img > 0
    # Square erosion: a pixel stays when every pixel within `erode` of it is lit (outside the
    # image counts as background).
    pad = np.pad(img > 0, erode, constant_values=False)
    for dy in range(-erode, erode + 1):
        for dx in range(-erode, erode + 1):
            inner &= pad[erode + dy:erode + dy + h, erode + dx:erode + dx + w]
    lit, n = int((img > 0).sum()), int(inner.sum())
    dark = inner & (img != 255)
    ys, xs = np.nonzero(dark)
    print("solid-interior lit=%d interior=%d off=%d min=%d%s" %
          (lit, n, int(dark.sum()), int(img[inner].min()) if n else -1,
           (" first_off=(%d,%d)" % (xs[0], ys[0])) if len(xs) else ""))
    return 0 if n >= min_pixels and not dark.any() else 1


def nifti_scaled(out, dtype, slope, inter):
    import nibabel as nib
    dtype = np.dtype(dtype)
    info = np.iinfo(dtype)
    shape = (70, 40, 33)
    n = int(np.prod(shape))
    rng = np.random.default_rng(11)
    data = rng.integers(int(info.min), int(info.max), n, dtype=np.int64, endpoint=True)
    data[:7] = [info.min, info.max, 0 if info.min < 0 else 1, info.min + 1, info.max - 1, info.min, info.max]
    data = data.astype(dtype).reshape(shape, order="F")
    hdr = nib.Nifti2Header()
    hdr.set_data_dtype(dtype)
    nib.save(nib.Nifti2Image(data, np.eye(4), header=hdr), out)
    raw = bytearray(open(out, "rb").read())
    raw[176:192] = np.array([slope, inter], dtype="<f8").tobytes()
    open(out, "wb").write(bytes(raw))
    back = nib.load(out)
    assert back.dataobj.slope == slope and back.dataobj.inter == inter, (back.dataobj.slope, back.dataobj.inter)
    assert np.array_equal(np.asanyarray(back.dataobj.get_unscaled()), data)
    return 0


def nifti_scaled_check(src_path, out_path, raw_path, raw_dtype, bound):
    import nibabel as nib
    src, out = nib.load(src_path), nib.load(out_path)
    a, b = np.asanyarray(src.dataobj.get_unscaled()), np.asanyarray(out.dataobj.get_unscaled())
    if a.shape != b.shape or not np.array_equal(a, b):
        print("extracted integers differ from the source's")
        return 1
    with np.errstate(over="ignore", invalid="ignore"):
        ref = src.get_fdata()
        if not np.array_equal(ref, out.get_fdata(), equal_nan=True):
            print("extracted scaling differs: %r %r vs %r %r" % (out.dataobj.slope, out.dataobj.inter, src.dataobj.slope, src.dataobj.inter))
            return 1
        rd = np.dtype(raw_dtype)
        got = np.fromfile(raw_path, dtype=rd).reshape(ref.shape, order="F").astype(np.float64)
        fmax = float(np.finfo(rd).max)
        finite = np.abs(ref) <= fmax
        half_ulp = np.spacing(np.abs(ref).astype(rd)).astype(np.float64) / 2
        err = np.abs(got - ref)
        over = ~finite & (got != np.sign(ref) * np.inf)
    bad = finite & (err > bound + half_ulp)
    print("nifti-scaled max_err=%r bound=%r range=[%r, %r] overflowing=%d wrong_overflow=%d" %
          (float(err[finite].max()), bound, float(ref.min()), float(ref.max()), int((~finite).sum()), int(over.sum())))
    return 0 if not bad.any() and not over.any() else 1


def long_volume(out, x, y, z):
    v = np.zeros((z, y, x), dtype=np.uint8)
    v[2:30, y - 10, 5:60] = 250                 # a one-voxel wall 10 voxels before the far end
    v[10:20, y // 2 - 40:y // 2 + 40, 20:44] = 180  # across the y brick borders in the middle
    v[0:32, 30:34, 0:8] = 120                   # near the start, the full depth
    v[15, 1000:1001, 62:64] = 200               # one voxel wide in x at the volume's edge
    v.tofile(out)
    return 0


def mip_y(raw, x, y, z, png, flipx):
    v = np.fromfile(raw, dtype=np.uint8).reshape(z, y, x)
    ref = v.max(axis=1).astype(np.int32)
    if flipx:
        ref = ref[:, ::-1]
    img = read_png(png)[:, :, 0]
    if img.shape != ref.shape:
        print("shape", img.shape, "!= reference", ref.shape)
        return 1
    d = np.abs(img - ref)
    print("mip-y max_diff=%d pixels_off=%d nonzero_ref=%d" % (d.max(), int((d > 0).sum()), int((ref > 0).sum())))
    return 0 if d.max() == 0 and (ref > 0).sum() > 0 else 1


def main():
    cmd = sys.argv[1]
    if cmd == "transmittance":
        png, depth, alpha = sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
        colour = [float(c) for c in sys.argv[5:8]]
        return transmittance(png, depth, alpha, colour, float(sys.argv[8]))
    if cmd == "sparse-mip":
        png, x0, y0, w, h, scale = sys.argv[2], float(sys.argv[3]), float(sys.argv[4]), int(sys.argv[5]), int(sys.argv[6]), int(sys.argv[7])
        boxes = [tuple(float(v) for v in b.split(",")) for b in sys.argv[8].split(";") if b]
        return sparse_mip(png, x0, y0, w, h, scale, boxes)
    if cmd == "solid-interior":
        return solid_interior(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]))
    if cmd == "nifti-scaled":
        return nifti_scaled(sys.argv[2], sys.argv[3], float(sys.argv[4]), float(sys.argv[5]))
    if cmd == "nifti-scaled-check":
        return nifti_scaled_check(sys.argv[2], sys.argv[3], sys.argv[4], sys.argv[5], float(sys.argv[6]))
    if cmd == "long-volume":
        return long_volume(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5]))
    if cmd == "mip-y":
        return mip_y(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5]), sys.argv[6], sys.argv[7] == "1")
    raise SystemExit("unknown command " + cmd)


if __name__ == "__main__":
    sys.exit(main())
