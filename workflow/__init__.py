"""hopperflow workflow: study files, execution on dask, the per-task datasets, the cube, the
analysis, tables, figures and the ``hopper`` command line.

The pipeline, one subpackage per stage::

    workflow.study     the study file: its schema, validation, the grid's tasks
    workflow.run       running the tasks (dask, locks, checkpoints, the plan, the bench)
    workflow.data      the merged cube and the ``ds.hopper`` accessor
    workflow.analysis  profiles, indices, fits, flow rates; convergence, design chart, tables
    workflow.figures   the paper's figures and the diagnostics

The names a user needs are here::

    from workflow import load_study, run_study, build_cube, format_plan
    study = load_study("studies/tiny.toml")
    print(format_plan(study, "outputs"))
    run_study(study, "outputs")
    cube = build_cube(study, "outputs")        # also write_tables, make_figures, derive

Importing the package registers the ``Dataset.hopper`` accessor; the names other than
``analysis`` and ``derive`` are imported when first used (``run_study`` brings the engine and
dask, ``make_figures`` matplotlib, which ``hopper --help`` need not wait for).
"""
from __future__ import annotations

import importlib

__version__ = "0.1.0"

from .data import accessor  # noqa: F401,E402  (registers the Dataset.hopper accessor)
from . import analysis  # noqa: E402
from .analysis import derive  # noqa: E402

#: name -> the module (below workflow) that defines it, imported on first use
_LAZY = {"load_study": "study.study", "run_study": "run.execute", "build_cube": "data.cube",
         "format_plan": "run.plan", "write_tables": "report.tables",
         "make_figures": "figures"}

__all__ = ["load_study", "run_study", "build_cube", "format_plan", "write_tables",
           "make_figures", "derive", "analysis", "__version__"]


def __getattr__(name: str):
    """The user-facing names of :data:`_LAZY`, imported when first asked for."""
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
