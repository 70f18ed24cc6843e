"""Shared pieces of the export and validate tests: a small run, VTK reading."""

from __future__ import annotations

import numpy as np

from trisplit.cli.main import main

SMALL_RUN = ["--set", "loading.sigma_max=1.5"]


def make_run(path, *extra: str):
    """A small finished run (about 1,800 grains, snapshots A-C) in ``path``."""
    assert main(["run", "--out", str(path), "--quiet", *SMALL_RUN, *extra]) == 0
    return path


def read_vtu_vtk(path):
    """Read ``path`` with VTK's own XML reader; raise on any VTK error.

    The reader does not raise on a broken file (it returns 0 cells and
    error code 0), so an ``ErrorEvent`` observer collects the errors.
    """
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkCommonCore import vtkCommand
    from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader

    errors = []
    reader = vtkXMLUnstructuredGridReader()
    reader.AddObserver(vtkCommand.ErrorEvent, lambda obj, event: errors.append(event))
    reader.SetFileName(str(path))
    reader.Update()
    grid = reader.GetOutput()
    if errors or reader.GetErrorCode() != 0 or grid.GetNumberOfCells() == 0:
        raise OSError(f"VTK could not read {path}: {errors}, error code {reader.GetErrorCode()}, "
                      f"{grid.GetNumberOfCells()} cells")
    cd, fd = grid.GetCellData(), grid.GetFieldData()
    cells = {cd.GetArrayName(i): vtk_to_numpy(cd.GetArray(i)) for i in range(cd.GetNumberOfArrays())}
    fields = {fd.GetArrayName(i): vtk_to_numpy(fd.GetArray(i))[0] for i in range(fd.GetNumberOfArrays())}
    points = vtk_to_numpy(grid.GetPoints().GetData())
    conn = vtk_to_numpy(grid.GetCells().GetConnectivityArray()).reshape(-1, 3)
    types = np.array([grid.GetCellType(i) for i in range(grid.GetNumberOfCells())])
    return {"cells": cells, "fields": fields, "points": points, "conn": conn, "types": types,
            "n_cells": grid.GetNumberOfCells()}
