"""Reads a Gmsh .msh with meshio (an independent reader, from PyPI) and
prints what it understood, as JSON: the point count, each cell block's
type and size, each physical group (meshio's cell sets, named from
$PhysicalNames) with the number of distinct nodes its cells use, and the
tetrahedra's total volume computed here from the coordinates."""
import json
import sys

import meshio
import numpy as np

m = meshio.read(sys.argv[1])
blocks = [[c.type, len(c.data)] for c in m.cells]
groups = {}
for name, per_block in m.cell_sets.items():
    nodes = set()
    for block, ids in zip(m.cells, per_block):
        if ids is None or len(ids) == 0:
            continue
        nodes.update(np.unique(block.data[np.asarray(ids)]).tolist())
    groups[name] = len(nodes)
volume = 0.0
for c in m.cells:
    if c.type in ("tetra", "tetra10"):
        p = m.points[c.data[:, :4]]
        a, b, d = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0], p[:, 3] - p[:, 0]
        volume += float(np.einsum("ij,ij->i", np.cross(a, b), d).sum() / 6.0)
print(json.dumps({"points": len(m.points), "blocks": blocks, "groups": groups, "volume": volume}))
