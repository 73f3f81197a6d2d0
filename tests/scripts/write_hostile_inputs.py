#!/usr/bin/python3
"""Writes hostile NIfTI, HDF5 and TIFF inputs into OUTDIR for tests/tools/test_bad_inputs.cpp.

Valid files are written by the libraries real tools use (nibabel, h5py, Pillow) and then damaged
byte-wise where the library would refuse to write the damage itself. Prints one line per file:
NAME<TAB>what is wrong with it.
"""
import os
import struct
import sys

import h5py
import nibabel as nib
import numpy as np
from PIL import Image

out = sys.argv[1]
os.makedirs(out, exist_ok=True)
made = []


def note(name, why):
    made.append((name, why))


def patch(path, offset, fmt, *values):
    with open(path, "r+b") as f:
        f.seek(offset)
        f.write(struct.pack(fmt, *values))


# ---- NIfTI-1 (348-byte header; dim at 40: int16[8], datatype at 70, bitpix 72, vox_offset 108)
vol = (np.arange(10 * 12 * 8, dtype=np.int16).reshape(8, 12, 10).T).copy()
ok = os.path.join(out, "nifti_ok.nii")
nib.save(nib.Nifti1Image(vol, np.eye(4)), ok)
note("nifti_ok.nii", "valid 10x12x8 int16")
raw = open(ok, "rb").read()


def nifti_variant(name, why, edits):
    p = os.path.join(out, name)
    open(p, "wb").write(raw)
    for off, fmt, vals in edits:
        patch(p, off, fmt, *vals)
    note(name, why)


nifti_variant("nifti_dims_zero.nii", "dim[1] = 0", [(42, "<h", (0,))])
nifti_variant("nifti_dims_negative.nii", "dim[2] = -5", [(44, "<h", (-5,))])
nifti_variant("nifti_dims_absurd.nii", "32767^3 float64, far larger than the file",
              [(42, "<hhh", (32767, 32767, 32767)), (70, "<hh", (64, 64))])
nifti_variant("nifti_dim0_bad.nii", "dim[0] = 9", [(40, "<h", (9,))])
nifti_variant("nifti_sizeof_hdr_bad.nii", "sizeof_hdr = 100 (not NIfTI-1 or 2)", [(0, "<i", (100,))])
nifti_variant("nifti_datatype_complex.nii", "datatype 32 (complex64), unsupported", [(70, "<hh", (32, 64))])
nifti_variant("nifti_datatype_unknown.nii", "datatype 999", [(70, "<hh", (999, 16))])
nifti_variant("nifti_vox_offset_past_end.nii", "vox_offset 1e9", [(108, "<f", (1e9,))])
nifti_variant("nifti_magic_bad.nii", "magic 'xx1\\0'", [(344, "4s", (b"xx1\0",))])
p = os.path.join(out, "nifti_data_truncated.nii")
open(p, "wb").write(raw[: len(raw) - 100])
note("nifti_data_truncated.nii", "voxel data 100 bytes short")

# NIfTI-2 (540-byte header; dim at 16: int64[8], datatype at 12)
ok2 = os.path.join(out, "nifti2_ok.nii")
nib.save(nib.Nifti2Image(vol, np.eye(4)), ok2)
note("nifti2_ok.nii", "valid NIfTI-2 10x12x8 int16")
raw2 = open(ok2, "rb").read()
p = os.path.join(out, "nifti2_dims_overflow.nii")
open(p, "wb").write(raw2)
patch(p, 16 + 8, "<qqq", 1 << 40, 1 << 40, 1 << 40)
note("nifti2_dims_overflow.nii", "dims 2^40 each: x 2 bytes overflows 64 bits")
p = os.path.join(out, "nifti2_dims_negative.nii")
open(p, "wb").write(raw2)
patch(p, 16 + 16, "<q", -3)
note("nifti2_dims_negative.nii", "dim[2] = -3")

# ---- HDF5
ok = os.path.join(out, "hdf5_ok.h5")
with h5py.File(ok, "w") as f:
    f.create_dataset("/exchange/data", data=np.arange(6 * 10 * 12, dtype=np.uint16).reshape(6, 10, 12),
                     chunks=(2, 10, 12), compression="gzip")
note("hdf5_ok.h5", "valid DXchange 12x10x6 uint16, gzip chunks")
with h5py.File(os.path.join(out, "hdf5_2d_only.h5"), "w") as f:
    f.create_dataset("image", data=np.zeros((10, 12), np.uint8))
note("hdf5_2d_only.h5", "no 3D/4D dataset")
with h5py.File(os.path.join(out, "hdf5_zero_extent.h5"), "w") as f:
    f.create_dataset("/exchange/data", shape=(0, 10, 12), dtype=np.uint16)
note("hdf5_zero_extent.h5", "dataset of shape 0x10x12")
with h5py.File(os.path.join(out, "hdf5_compound.h5"), "w") as f:
    f.create_dataset("/exchange/data", shape=(2, 3, 4), dtype=np.dtype([("a", "<i4"), ("b", "<f4")]))
note("hdf5_compound.h5", "compound element type")
with h5py.File(os.path.join(out, "hdf5_strings.h5"), "w") as f:
    f.create_dataset("/exchange/data", data=np.array([[[b"ab"] * 4] * 3] * 2))
note("hdf5_strings.h5", "string element type")
with h5py.File(os.path.join(out, "hdf5_5d.h5"), "w") as f:
    f.create_dataset("/exchange/data", shape=(2, 2, 2, 2, 2), dtype=np.uint8)
note("hdf5_5d.h5", "five dimensions")
open(os.path.join(out, "hdf5_garbage.h5"), "wb").write(b"\x89HDF\r\n\x1a\n" + bytes(range(256)) * 4)
note("hdf5_garbage.h5", "HDF5 signature then garbage")

# ---- TIFF
stack = np.arange(3 * 12 * 16, dtype=np.uint16).reshape(3, 12, 16)
for z in range(3):
    Image.fromarray(stack[z]).save(os.path.join(out, "tiff_ok_%03d.tif" % z))
note("tiff_ok_000.tif", "valid slice 16x12 uint16 (three slices _000.._002)")
Image.fromarray(np.zeros((13, 16), np.uint16)).save(os.path.join(out, "tiff_other_size.tif"))
note("tiff_other_size.tif", "16x13 slice: mismatches the 16x12 stack")
Image.fromarray(np.zeros((12, 16), np.uint8)).save(os.path.join(out, "tiff_other_type.tif"))
note("tiff_other_type.tif", "uint8 slice: mismatches the uint16 stack")
p = os.path.join(out, "tiff_garbage.tif")
open(p, "wb").write(b"II*\x00" + struct.pack("<I", 0xFFFFFF00) + bytes(64))
note("tiff_garbage.tif", "TIFF magic, first IFD offset past the end")
p = os.path.join(out, "tiff_ifd_loop.tif")
# One IFD with zero entries whose next-IFD offset points at itself.
open(p, "wb").write(b"II*\x00" + struct.pack("<I", 8) + struct.pack("<H", 0) + struct.pack("<I", 8))
note("tiff_ifd_loop.tif", "IFD chain that loops onto itself")

for name, why in made:
    print(name + "\t" + why)
