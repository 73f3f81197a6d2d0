#!/usr/bin/python3
"""Independent references for the sokudo-play tests (numpy only; PNGs decoded here with zlib).

  player_images.py volume KIND X Y Z OUT.raw         write a generated u8 volume (z, y, x order)
  player_images.py big X Y Z OUT.raw [u16]           a large patterned u8 (or u16) volume, written slab by slab
  player_images.py nifti-raw IN.nii OUT.raw           a NIfTI's scaled data as f32 raw, x fastest (nibabel)
  player_images.py mip RAW X Y Z PNG LO HI SCALE TOL  compare a +z ortho MIP PNG with max over z
        (SCALE 1: voxel centres; SCALE 2: bilinear in x-y between voxels, clamp to edge)
  player_images.py diff A.png B.png TOL               max per-channel difference <= TOL
  player_images.py nonblank PNG                       the picture has structure (not one colour)
  player_images.py coarser A.png REF.png COARSE.png   A (some bricks drawn from coarser levels) has no
        hole where REF has content, and errs less against REF than COARSE (everything coarser) does
  player_images.py ball-nifti NX NY NZ SZ OUT.nii     a ball of radius 20 (physical units) at the centre of
        an NX x NY x NZ u8 volume with voxel spacing 1 x 1 x SZ, written by nibabel
  player_images.py silhouettes A.png B.png FRACTION   the bright (> 100) pixel masks of two pictures differ
        on at most FRACTION of the bright pixels (and both are non-empty)
Prints a one-line summary; exit status 0 on success, 1 on mismatch.
"""
import struct
import sys
import zlib

import numpy as np


def read_png(path):
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    pos, idat, w = 8, b"", 0
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, h, depth, ctype = struct.unpack(">IIBB", body[:10])
            channels = {6: 4, 2: 3, 0: 1, 4: 2}[ctype]
            assert depth == 8, "8-bit PNG expected"
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    raw = zlib.decompress(idat)
    stride = w * channels
    out = np.zeros((h, stride), dtype=np.int32)
    prev = np.zeros(stride, dtype=np.int32)
    for y in range(h):
        f = raw[y * (stride + 1)]
        line = np.frombuffer(raw, dtype=np.uint8, count=stride, offset=y * (stride + 1) + 1).astype(np.int32)
        cur = np.zeros(stride, dtype=np.int32)
        for x in range(stride):
            a = cur[x - channels] if x >= channels else 0
            b = prev[x]
            c = prev[x - channels] if x >= channels else 0
            if f == 0: p = 0
            elif f == 1: p = a
            elif f == 2: p = b
            elif f == 3: p = (a + b) // 2
            else:
                pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
                p = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
            cur[x] = (line[x] + p) & 255
        out[y] = cur
        prev = cur
    return out.reshape(h, w, channels)


def generate(kind, x, y, z):
    zz, yy, xx = np.meshgrid(np.arange(z), np.arange(y), np.arange(x), indexing="ij")
    rng = np.random.default_rng(7)
    if kind == "random":
        return rng.integers(0, 256, size=(z, y, x), dtype=np.uint8)
    if kind == "smooth":  # smooth blobs plus noise: a realistic range of values across bricks
        v = 120 + 60 * np.sin(xx / 9.0) * np.cos(yy / 7.0) + 50 * np.sin(zz / 5.0) + rng.normal(0, 8, (z, y, x))
        return np.clip(v, 0, 255).astype(np.uint8)
    if kind == "ball":  # noisy ball filling the box's inscribed sphere: about half the voxels empty
        r = np.sqrt(((xx - x / 2) / (x / 2)) ** 2 + ((yy - y / 2) / (y / 2)) ** 2 + ((zz - z / 2) / (z / 2)) ** 2)
        v = np.where(r < 0.98, 110 + 60 * np.sin(xx / 6.0) * np.cos(zz / 8.0) + rng.normal(0, 12, (z, y, x)), 0)
        return np.clip(v, 0, 255).astype(np.uint8)
    if kind == "half":  # noisy content in the lower half of z, the upper half empty (50% empty)
        v = np.where(zz < z // 2, 110 + 60 * np.sin(xx / 6.0) * np.cos(yy / 8.0) + rng.normal(0, 12, (z, y, x)), 0)
        return np.clip(v, 0, 255).astype(np.uint8)
    if kind == "sphere":  # a shell in an empty box: about half of the bricks empty
        r = np.sqrt(((xx - x / 2) / (x / 2)) ** 2 + ((yy - y / 2) / (y / 2)) ** 2 + ((zz - z / 2) / (z / 2)) ** 2)
        v = np.where(r < 0.55, 80 + 150 * np.clip(1 - r / 0.55, 0, 1) + rng.normal(0, 10, (z, y, x)), 0)
        return np.clip(v, 0, 255).astype(np.uint8)
    if kind == "step":  # noisy content at x < x/3, y < y/2 - 2, z < z/2 - 1: faces on, 2 and 1 voxels short of brick borders
        inside = (xx < x // 3) & (yy < y // 2 - 2) & (zz < z // 2 - 1)
        v = np.where(inside, 110 + 60 * np.sin(yy / 6.0) + rng.normal(0, 12, (z, y, x)), 0)
        return np.clip(v, 0, 255).astype(np.uint8)
    raise SystemExit("unknown kind " + kind)


def mip(raw, x, y, z, png, lo, hi, scale, tol):
    dt = np.float32 if raw.endswith(".f32") else np.uint8
    v = np.fromfile(raw, dtype=dt).reshape(z, y, x).astype(np.float64)
    if scale == 1:
        m = v.max(axis=0)
    else:
        # Sample positions (c + 0.5) / scale in voxel coordinates; voxel i's value sits at i + 0.5.
        def axis(n):
            p = (np.arange(n * scale) + 0.5) / scale - 0.5
            i0 = np.clip(np.floor(p).astype(int), 0, n - 1)
            i1 = np.clip(i0 + 1, 0, n - 1)
            f = np.clip(p - np.floor(p), 0, 1)
            f = np.where(p < 0, 0, f)
            return i0, i1, f
        x0, x1, fx = axis(x)
        y0, y1, fy = axis(y)
        vy = v[:, y0, :] * (1 - fy)[None, :, None] + v[:, y1, :] * fy[None, :, None]
        vxy = vy[:, :, x0] * (1 - fx)[None, None, :] + vy[:, :, x1] * fx[None, None, :]
        m = vxy.max(axis=0)
    ref = np.round(255 * np.clip((m - lo) / (hi - lo), 0, 1))
    img = read_png(png)[:, :, 0].astype(np.float64)
    if img.shape != ref.shape:
        print("shape", img.shape, "!= reference", ref.shape)
        return 1
    d = np.abs(img - ref)
    print("mip max_diff=%d mean_diff=%.4f pixels_over_tol=%d" % (d.max(), d.mean(), int((d > tol).sum())))
    return 0 if d.max() <= tol else 1


def main():
    cmd = sys.argv[1]
    if cmd == "big":  # KIND-free large u8 volume written slab by slab (stored, non-constant bricks)
        x, y, z, out = int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
        wide = len(sys.argv) > 6 and sys.argv[6] == "u16"
        yy, xx = np.meshgrid(np.arange(y), np.arange(x), indexing="ij")
        base = ((xx // 3 + yy // 5) & 127).astype(np.uint16 if wide else np.uint8)
        with open(out, "wb") as f:
            for k in range(z):
                slab = base + (k % 97)
                f.write((slab * 257 if wide else slab).astype(base.dtype).tobytes())
        return 0
    if cmd == "ball-nifti":
        import nibabel
        nx, ny, nz, sz, out = int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), float(sys.argv[5]), sys.argv[6]
        zz, yy, xx = np.meshgrid((np.arange(nz) + 0.5) * sz, np.arange(ny) + 0.5, np.arange(nx) + 0.5, indexing="ij")
        r = np.sqrt((xx - nx / 2) ** 2 + (yy - ny / 2) ** 2 + (zz - nz * sz / 2) ** 2)
        v = np.where(r < 20, 200, 0).astype(np.uint8).transpose(2, 1, 0)  # x, y, z for nibabel
        nibabel.save(nibabel.Nifti1Image(v, np.diag([1.0, 1.0, sz, 1.0])), out)
        return 0
    if cmd == "silhouettes":
        a, b = read_png(sys.argv[2])[..., 0] > 100, read_png(sys.argv[3])[..., 0] > 100
        diff = int((a ^ b).sum())
        frac = diff / max(1, int(a.sum()))
        print("silhouettes: %d and %d bright pixels, %d differ (%.3f)" % (a.sum(), b.sum(), diff, frac))
        return 0 if a.sum() > 0 and b.sum() > 0 and frac <= float(sys.argv[4]) else 1
    if cmd == "volume":
        kind, x, y, z, out = sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5]), sys.argv[6]
        generate(kind, x, y, z).tofile(out)
        return 0
    if cmd == "nifti-raw":
        import nibabel
        img = nibabel.load(sys.argv[2])
        d = np.asarray(img.dataobj, dtype=np.float64)
        d = d.reshape(d.shape[:3])
        # nibabel's array is indexed [i, j, k]; store x (i) fastest.
        np.ascontiguousarray(d.transpose(2, 1, 0)).astype(np.float32).tofile(sys.argv[3])
        print("%d %d %d %g %g" % (d.shape[0], d.shape[1], d.shape[2], d.min(), d.max()))
        return 0
    if cmd == "mip":
        raw, x, y, z, png = sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5]), sys.argv[6]
        return mip(raw, x, y, z, png, float(sys.argv[7]), float(sys.argv[8]), int(sys.argv[9]), float(sys.argv[10]))
    if cmd == "diff":
        a, b = read_png(sys.argv[2]), read_png(sys.argv[3])
        if a.shape != b.shape:
            print("shapes differ", a.shape, b.shape)
            return 1
        d = np.abs(a - b)
        print("diff max=%d mean=%.4f" % (d.max(), d.mean()))
        return 0 if d.max() <= float(sys.argv[4]) else 1
    if cmd == "coarser":  # A drawn with some bricks from coarser levels, against REF and COARSE
        a, ref, coarse = (read_png(p)[..., :3].astype(np.int64) for p in sys.argv[2:5])
        holes = int(((ref.max(axis=2) > 0) & (a.max(axis=2) == 0)).sum())
        err, coarse_err = np.abs(a - ref).mean(), np.abs(coarse - ref).mean()
        print("holes %d, mean error %.4f (all coarser: %.4f)" % (holes, err, coarse_err))
        # No pixel with content loses it, and mixing in coarser bricks errs less than all coarser.
        return 0 if holes == 0 and err <= coarse_err else 1
    if cmd == "nonblank":
        a = read_png(sys.argv[2])[:, :, :3]
        flat = a.reshape(-1, 3)
        distinct = len(np.unique(flat, axis=0))
        print("distinct colours %d, std %.2f" % (distinct, a.std()))
        return 0 if distinct > 8 and a.std() > 2 else 1
    raise SystemExit("unknown command " + cmd)


if __name__ == "__main__":
    sys.exit(main())
