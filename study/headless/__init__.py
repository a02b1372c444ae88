"""Many episodes with no person: the headless studies (docs/design.md §6, §10).

* :mod:`~study.headless.tasks`: an episode as a task, its records, and the run loop of
  ``reproduce`` and ``sweep`` (:func:`~study.headless.tasks.run_pending`);
* :mod:`~study.headless.grid`: a sweep's grid;
* :mod:`~study.headless.files`: one episode's files (``trajectory.parquet``, ``summary.json``);
* :mod:`~study.headless.report` and :mod:`~study.headless.figures`: a reproduction's
  report and the episodes' figures;
* :mod:`~study.headless.solver_bench`: the MPC solvers timed on recorded problems.
"""
