"""Reads the `volume.vti` of `poresph export vtk` with VTK's own XML reader and compares it with
the volume file the run was given (NumPy, PoreSpy's convention: im[x, y, z], True = pore).

Usage: read_vti.py VOLUME.vti VOLUME.npy
Prints one JSON object: the dimensions, spacing and the number of voxels that differ.
"""
import json
import sys

import numpy as np
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkIOXML import vtkXMLImageDataReader


def main():
    vti, npy = sys.argv[1], sys.argv[2]
    r = vtkXMLImageDataReader()
    r.SetFileName(vti)
    r.Update()
    if r.GetErrorCode() != 0:
        raise SystemExit(f"vtk could not read {vti}")
    image = r.GetOutput()
    # point dimensions are one more than the cells along each axis
    cells = [d - 1 for d in image.GetDimensions()]
    solid = vtk_to_numpy(image.GetCellData().GetArray("solid"))
    # VTK's cells run x fastest: as im[x, y, z] in Fortran order
    ours = solid.reshape(cells, order="F").astype(bool)
    theirs = ~np.load(npy).astype(bool)
    print(json.dumps({
        "cells": cells,
        "spacing": list(image.GetSpacing()),
        "origin": list(image.GetOrigin()),
        "shape": list(theirs.shape),
        "differing": int(np.count_nonzero(ours != theirs)) if ours.shape == theirs.shape else -1,
        "solid_fraction": float(ours.mean()),
    }))


if __name__ == "__main__":
    main()
