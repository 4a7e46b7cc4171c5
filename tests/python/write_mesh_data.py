"""Writes a mesh with point and cell data arrays through meshio (an
independent writer, from PyPI), in the formats vesselsim reads arrays
from: .vtu with zlib-compressed binary data, .vtu ASCII, Gmsh 4.1
binary ($NodeData / $ElementData), and legacy .vtk, ASCII and binary.

Usage: write_mesh_data.py IN.json OUT_STEM
IN.json: {"points": [[x, y, z], ...], "cells": [[type, [[i, ...], ...]], ...],
          "point_data": {name: [...]}, "cell_data": {name: [[...] per block]}}
Prints the files written, one per line. (meshio 5.3.5 writes numpy 2
scalars into ASCII Gmsh data as 'np.float64(…)', so ASCII Gmsh is not
written here.)"""
import json
import sys
import warnings

import meshio
import numpy as np

spec = json.load(open(sys.argv[1]))
stem = sys.argv[2]
mesh = meshio.Mesh(
    np.array(spec["points"], dtype=float),
    [(t, np.array(c, dtype=int)) for t, c in spec["cells"]],
    point_data={k: np.array(v, dtype=float) for k, v in spec["point_data"].items()},
    cell_data={
        k: [np.array(b, dtype=float) for b in v] for k, v in spec["cell_data"].items()
    },
)
written = []
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    for suffix, fmt, kw in [
        (".vtu", "vtu", {}),
        ("_ascii.vtu", "vtu", {"binary": False}),
        ("_bin41.msh", "gmsh", {"binary": True}),
        ("_legacy.vtk", "vtk", {"binary": False}),
        ("_legacy_bin.vtk", "vtk", {"binary": True}),
    ]:
        path = stem + suffix
        out = mesh
        if fmt == "gmsh" and len(mesh.cells) > 1:
            # meshio's 4.1 writer needs every node's entity when there are
            # several cell types: put them all in volume entity 1.
            out = meshio.Mesh(
                mesh.points,
                mesh.cells,
                point_data={
                    **mesh.point_data,
                    "gmsh:dim_tags": np.tile([3, 1], (len(mesh.points), 1)),
                },
                cell_data={
                    **mesh.cell_data,
                    "gmsh:physical": [np.ones(len(c.data), dtype=int) for c in mesh.cells],
                    "gmsh:geometrical": [np.ones(len(c.data), dtype=int) for c in mesh.cells],
                },
            )
        meshio.write(path, out, file_format=fmt, **kw)
        written.append(path)
print("\n".join(written))
