"""The case: one case of a run (held, system, planned) on any plant, period by period.

- :mod:`.loop`: :func:`~twin.case.loop.run_case`, the loop's state and its parts: the set-up
  (:mod:`.setup`), what a period admits (segments, pictures), the period itself
  (:mod:`.period`) and the ending (:mod:`.ending`);
- :mod:`.result`: what a case did (:class:`~twin.case.result.CaseResult`), its figures;
- :mod:`.record`: a period's deviation and its row; :mod:`.accuracy`: the tool against
  the parts' real edges; :mod:`.segments`: segments sampled in a thread; :mod:`.parts`:
  the scene's parts arriving; :mod:`.q7_planning`: the planned case's planner in the loop.

May import: ``control``, ``vision``, ``inspection``, ``drawings``, :mod:`twin.files`,
:mod:`twin.plants` (as the :class:`~twin.plants.base.Plant` protocol), :mod:`twin.camera`,
:mod:`twin.runfolder`, :mod:`twin.signals`. Not the run (:mod:`twin.runs`), the report,
the campaigns or the command line: a case knows nothing of how many cases a run has.
"""
