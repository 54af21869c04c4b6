"""The camera in the loop: a picture of each part turned into its tool path.

- :mod:`.worker`: the camera worker, a process of its own the case loop hands pictures to
  and takes paths from (:mod:`.process` is that process's main);
- :mod:`.capture`: one picture planned (the vision, the path frame, the picture saved);
- :mod:`.watch`: a real camera or a recording replayed, watched for parts that arrive;
- :mod:`.against_drawing`: a seen part inspected against its drawing.

May import: ``vision``, ``inspection``, ``drawings``, ``control``, :mod:`twin.files`,
:mod:`twin.sim` (the twin's camera renders). Not the case, the run, the report or the
command line.
"""
