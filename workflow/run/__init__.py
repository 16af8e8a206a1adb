"""Running a study's tasks.

:mod:`~workflow.run.execute` (``run_study``: the tasks on dask, retries, failures, the
summary), :mod:`~workflow.run.task` (one task: parameters -> ``sim.hopper.HopperRun`` -> its
NetCDF file), :mod:`~workflow.run.taskfile` (the check of a task file),
:mod:`~workflow.run.layout` (the study's folders and files, a task's state),
:mod:`~workflow.run.outdir` (can the output folder be written), :mod:`~workflow.run.lock`
(one run per study), :mod:`~workflow.run.plan` (``hopper plan``: states and costs),
:mod:`~workflow.run.progress` (the progress display), :mod:`~workflow.run.idle` (the idle
cores' threads at the end of a study), :mod:`~workflow.run.bench` and
:mod:`~workflow.run.benchrecord` (``hopper bench`` and its record), and the text helpers
:mod:`~workflow.run.timefmt` and :mod:`~workflow.run.texttable`.
"""
