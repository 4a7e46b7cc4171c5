"""Reads a .vtu with VTK (the library ParaView is built on) and prints what
it understood, as JSON: point and cell counts, the cell types, the
volume VTK integrates over the cells (through its own quadratic
tetrahedron's shape functions), and the largest `displacement`."""
import json
import sys

import vtk
from vtk.util.numpy_support import vtk_to_numpy

reader = vtk.vtkXMLUnstructuredGridReader()
reader.SetFileName(sys.argv[1])
reader.Update()
grid = reader.GetOutput()
types = sorted({grid.GetCellType(i) for i in range(grid.GetNumberOfCells())})
integrate = vtk.vtkIntegrateAttributes()
integrate.SetInputData(grid)
integrate.Update()
volume = integrate.GetOutput().GetCellData().GetArray("Volume").GetValue(0)
disp = vtk_to_numpy(grid.GetPointData().GetArray("displacement"))
print(json.dumps({
    "points": grid.GetNumberOfPoints(),
    "cells": grid.GetNumberOfCells(),
    "types": types,
    "volume": volume,
    "max_displacement": float((disp ** 2).sum(axis=1).max() ** 0.5),
}))
