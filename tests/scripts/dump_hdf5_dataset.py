#!/usr/bin/env python3
"""Reads one HDF5 dataset with h5py and writes its stored values as raw bytes in host byte
order, numpy C order (x fastest): the independent reference for sokudo's HDF5 reader.

  dump_hdf5_dataset.py IN.h5 DATASET OUT.raw   (prints the shape and dtype)
"""
import sys

import h5py
import numpy as np

with h5py.File(sys.argv[1], "r") as f:
    d = f[sys.argv[2]][()]
d = np.ascontiguousarray(d.astype(d.dtype.newbyteorder("=")))
d.tofile(sys.argv[3])
print(",".join(str(s) for s in d.shape), d.dtype.str)
