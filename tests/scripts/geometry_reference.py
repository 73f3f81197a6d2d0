#!/usr/bin/env python3
"""Independent writers and judges for voxel geometry (tests/formats/test_geometry.cpp).

  geometry_reference.py write DIR
      DIR/ct.raw (u16, 40 x 30 x 20, x fastest) and the same voxels as
      DIR/ct_element.h5   /exchange/data with element_size_um = (1500, 957, 957)   (h5py)
      DIR/ct_imagej.tif   ImageJ hyperstack, resolution 1/957 per um, spacing 1500  (tifffile)
      DIR/ct_dxchange.h5  /exchange/data, DXchange objective/resolution 0.957 mm   (h5py)
      DIR/ct_nxdata.h5    NeXus /entry/data (NXdata): x centres 5 + 0.25 i um, y edges -3 + 0.5 i,
                          z centres 100 - 2 i (descending)                          (h5py)
      DIR/ct_minc.h5      MINC2 layout, steps 0.957/0.957/1.5 mm, starts 10/-20/30 (h5py)
      DIR/ct_minc_rot.h5  the same turned 30 degrees about z by direction_cosines, z step -1.5
      DIR/ct_cm.tif       plain TIFF, XResolution 1/0.0957 per cm                  (tifffile)
      DIR/bad_imagej.tif  ImageJ spacing=0 ;  DIR/bad_element.h5  element_size_um (nan, 1, 1)
      DIR/bad_minc.h5     MINC2 steps (nan, 1, -2): the map is not finite
  geometry_reference.py rotated OUT.nii
      a 48 x 32 x 24 u8 block (voxels 1 x 1.5 x 2) whose sform and qform rotate it 30 degrees about
      z and 20 about x, translated to (10, -5, 3); prints the 3x3 part (column-major) as JSON
  geometry_reference.py singular OUT.nii      the same voxels with a singular sform (and no qform)
  geometry_reference.py same-affine A.nii B.nii   exit 0 when nibabel reads the same affine and voxels
  geometry_reference.py nifti OUT.nii SX,SY,SZ OX,OY,OZ UNIT
      exit 0 when nibabel reads zooms SX,SY,SZ, spatial unit UNIT and an affine whose voxel (0,0,0)
      centre lies at the corner O + S / 2 with axis-aligned columns S.
"""
import sys

import numpy as np


def volume():
    return (np.random.default_rng(7).random((20, 30, 40)) * 4000).astype(np.uint16)


def write(d):
    import h5py
    import tifffile
    v = volume()
    v.tofile(f"{d}/ct.raw")
    with h5py.File(f"{d}/ct_element.h5", "w") as f:
        f.create_dataset("/exchange/data", data=v).attrs["element_size_um"] = [1500.0, 957.0, 957.0]
    tifffile.imwrite(f"{d}/ct_imagej.tif", v, imagej=True, resolution=(1 / 957, 1 / 957),
                     metadata={"spacing": 1500.0, "unit": "um"})
    with h5py.File(f"{d}/ct_dxchange.h5", "w") as f:
        f["/exchange/data"] = v
        r = f.create_dataset("/measurement/instrument/detection_system/objective/resolution", data=0.957)
        r.attrs["units"] = "mm"  # h5py: a UTF-8 variable-length string
    with h5py.File(f"{d}/ct_nxdata.h5", "w") as f:
        e = f.create_group("entry")
        e.attrs["NX_class"] = "NXentry"
        g = e.create_group("data")
        g.attrs["NX_class"] = "NXdata"
        g.attrs["signal"] = "data"
        g.attrs["axes"] = ["z", "y", "x"]
        g["data"] = v
        g.create_dataset("x", data=5 + 0.25 * np.arange(40)).attrs["units"] = "um"
        g.create_dataset("y", data=-3 + 0.5 * np.arange(31)).attrs["units"] = "um"
        g.create_dataset("z", data=100 - 2.0 * np.arange(20)).attrs["units"] = "um"
    with h5py.File(f"{d}/ct_minc.h5", "w") as f:
        f["/minc-2.0/image/0/image"] = v
        for name, step, start in (("xspace", 0.957, 10.0), ("yspace", 0.957, -20.0), ("zspace", 1.5, 30.0)):
            ds = f.create_dataset(f"/minc-2.0/dimensions/{name}", data=0)
            ds.attrs["step"] = step
            ds.attrs["start"] = start
            ds.attrs["units"] = np.bytes_(b"mm")
    with h5py.File(f"{d}/ct_minc_rot.h5", "w") as f:  # turned 30 degrees about z, z running down
        f["/minc-2.0/image/0/image"] = v
        c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
        for name, step, start, cos in (("xspace", 0.957, 10.0, [c, s, 0]), ("yspace", 0.957, -20.0, [-s, c, 0]),
                                       ("zspace", -1.5, 30.0, [0, 0, 1])):
            ds = f.create_dataset(f"/minc-2.0/dimensions/{name}", data=0)
            ds.attrs["step"] = step
            ds.attrs["start"] = start
            ds.attrs["direction_cosines"] = cos
    tifffile.imwrite(f"{d}/ct_cm.tif", v, resolution=(1 / 0.0957, 1 / 0.0957, "CENTIMETER"))
    tifffile.imwrite(f"{d}/bad_imagej.tif", v, imagej=True, resolution=(1, 1), metadata={"spacing": 0.0})
    with h5py.File(f"{d}/bad_minc.h5", "w") as f:  # a NaN step: no usable map
        f["/minc-2.0/image/0/image"] = v
        for name, step in (("xspace", float("nan")), ("yspace", 1.0), ("zspace", -2.0)):
            f.create_dataset(f"/minc-2.0/dimensions/{name}", data=0).attrs["step"] = step
    with h5py.File(f"{d}/bad_element.h5", "w") as f:
        f.create_dataset("/exchange/data", data=v).attrs["element_size_um"] = [float("nan"), 1.0, 1.0]


def rotated_volume():
    v = np.zeros((48, 32, 24), np.uint8)  # x, y, z
    v[6:42, 10:22, 6:18] = 200
    v[30:42, 10:22, 6:12] = 255
    return v


def rotation(axis, deg):
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    m = np.eye(3)
    i, j = [(1, 2), (0, 2), (0, 1)][axis]
    m[i, i], m[i, j], m[j, i], m[j, j] = c, -s, s, c
    return m


def write_rotated(path, singular=False):
    import json
    import nibabel as nib
    a = rotation(2, 30) @ rotation(0, 20) @ np.diag([1.0, 1.5, 2.0])
    if singular:
        a[:, 2] = a[:, 0] + a[:, 1]
    aff = np.eye(4)
    aff[:3, :3] = a
    aff[:3, 3] = [10, -5, 3]
    img = nib.Nifti1Image(rotated_volume(), aff)
    img.set_sform(aff, 1)
    img.set_qform(None if singular else aff, 0 if singular else 1)
    nib.save(img, path)
    print(json.dumps([list(img.affine[:3, c]) for c in range(3)]))


def same_affine(a_path, b_path):
    import nibabel as nib
    a, b = nib.load(a_path), nib.load(b_path)
    same_vox = np.array_equal(np.asarray(a.dataobj), np.asarray(b.dataobj))
    d = np.abs(a.affine - b.affine).max()
    print("affine max difference %g, voxels %s" % (d, "equal" if same_vox else "differ"))
    return 0 if d <= 1e-6 and same_vox else 1


def check_nifti(path, spacing, origin, unit):
    import nibabel as nib
    img = nib.load(path)
    s = np.array([float(x) for x in spacing.split(",")])
    o = np.array([float(x) for x in origin.split(",")])
    zooms = np.array(img.header.get_zooms()[:3], dtype=float)
    got_unit = img.header.get_xyzt_units()[0]
    want = np.diag(list(s) + [1.0])
    want[:3, 3] = o + s / 2
    ok = np.allclose(zooms, s, rtol=1e-6) and got_unit == unit and np.allclose(img.affine, want, rtol=1e-6,
                                                                                  atol=1e-6)
    if not ok:
        print(f"{path}: zooms {zooms} unit {got_unit} affine\n{img.affine}\nwanted zooms {s} unit {unit}\n{want}")
        return 1
    return 0


def main():
    if sys.argv[1] == "write":
        write(sys.argv[2])
        return 0
    if sys.argv[1] in ("rotated", "singular"):
        write_rotated(sys.argv[2], sys.argv[1] == "singular")
        return 0
    if sys.argv[1] == "same-affine":
        return same_affine(sys.argv[2], sys.argv[3])
    if sys.argv[1] == "nifti":
        return check_nifti(*sys.argv[2:6])
    print(__doc__)
    return 2


if __name__ == "__main__":
    sys.exit(main())
