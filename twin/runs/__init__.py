"""The run: a scene's cases into a run folder (:func:`~twin.runs.scene_run.run_scene`,
public as :func:`twin.run_scene`), with typed options (:mod:`.options`), the cases one by
one or side by side in two processes, the sinks a case writes to, and its lines and
progress reported through a callback, never printed.

May import: the case (:mod:`twin.case`), :mod:`twin.files`, :mod:`twin.plants`,
:mod:`twin.runfolder`, the outputs (:mod:`twin.recording`, :mod:`twin.partslog`), the
report (to draw the finished run's figures), :mod:`twin.signals`. Not the campaigns or the
command line.
"""
