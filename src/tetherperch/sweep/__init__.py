"""Sweeps: design points x seeds through the stages, on this machine or a Ray cluster.

``spec`` reads the sweep file, ``trials`` runs one trial (the same code on every backend),
``backends`` schedules trials (local processes or Ray tasks), ``results`` writes the table
row by row and resumes it, ``figures`` draws it, ``runner`` ties them together. Ray is
imported only by ``backends.run_ray``. docs/sweep.md has the file format and the columns.
"""

from tetherperch.sweep.runner import SweepResult, run_sweep
from tetherperch.sweep.spec import SweepSpec, load_spec

__all__ = ["SweepResult", "SweepSpec", "load_spec", "run_sweep"]
