"""The test suite's helpers, a package beside the tests (pytest puts ``tests/`` on the path of
the test modules it collects, so ``from helpers import fake_task`` needs no path editing):

- :mod:`helpers.fake_task`: task functions that stand in for the engine (milliseconds each),
  named ``helpers.fake_task:run_task`` in ``HOPPER_TASK_FUNCTION`` for a ``hopper`` process;
- :mod:`helpers.synthetic`: raw cubes and run results with known profiles and laws;
- :mod:`helpers.twobody`: two-grain collisions and their analytic references;
- :mod:`helpers.vtkread`: a reader of the VTK XML files ``hopper export`` writes.
"""
