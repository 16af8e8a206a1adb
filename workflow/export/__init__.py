"""``hopper export``: the results of a study's tasks as VTK files, where DEM users look at
them (ParaView and other VTK readers), as LAMMPS ``dump vtk``, LIGGGHTS, MercuryDPM and Yade's
VTKExporter write theirs.

A stage after the runs, beside the cube: it reads the task files (their end-of-run snapshot of
the grains and their (r, z) sums, through :mod:`workflow.data.cube`'s loader and
:mod:`workflow.analysis`), never runs a task. Modules: :mod:`~workflow.export.vtk` (the VTK
writers, by the optional library pyevtk: ``pip install "hopperflow[vtk]"``) and
:mod:`~workflow.export.tasks` (which files for which tasks: :func:`export_study`).
"""
from .tasks import export_dir, export_study
from .vtk import EXTRA, ExportError

__all__ = ["export_study", "export_dir", "ExportError", "EXTRA"]
