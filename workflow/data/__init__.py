"""The study's data after the run: :mod:`~workflow.data.cube` merges the task files into
``cube.nc`` (the swept keys as dimensions, missing tasks NaN) and :mod:`~workflow.data.accessor`
gives every dataset the ``ds.hopper`` accessor of the analysis; :mod:`~workflow.data.compact`
writes the compact cube (the derived variables only, ``hopper analyze --compact``)."""
