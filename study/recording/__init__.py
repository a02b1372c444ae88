"""The lab recording format, for its writer (``study.lab``) and its readers (``study.analysis``, ``fit``).

Its one specification is docs/recording.md. Modules:

* :mod:`~study.recording.bids`: the BIDS naming (:class:`~study.recording.bids.RunName`)
  and the one walk of a recordings root (:func:`~study.recording.bids.find_runs`);
* :mod:`~study.recording.columns`: the run tables' columns and their descriptions;
* :mod:`~study.recording.files`: bounded readers, sidecars and the run lock probe;
* :mod:`~study.recording.recorder` and :mod:`~study.recording.recover`: writing a run,
  and closing one a crash left open;
* :mod:`~study.recording.dataset`: the root's BIDS dataset files;
* :mod:`~study.recording.cohort_root`: a root a cohort writes into (its record, resuming,
  participants put in place whole);
* :mod:`~study.recording.protocol`: a protocol's structure (blocks, conditions,
  counterbalancing);
* :mod:`~study.recording.error_logs`: recorded tracking errors read for fits.

Like PsychoPy's data layer, it never imports the window, the hardware or the planner:
neither pygame nor CasADi (tests/test_architecture.py checks it).
"""
