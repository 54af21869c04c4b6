"""Commissioning: a real cell checked before anything moves (``twincell check``).

- :mod:`.verdicts`: one verdict a line, the table and its JSON;
- :mod:`.robot`: the controller's program answering, its counters, the joints read
  against the scene's limits, the TCP where the twin puts it, and the move the run would
  make to the path's start: never a motion command (only MXT's command 0);
- :mod:`.conveyor`: the board's firmware, its build against the cell's drive file, the
  encoder, the home switch, a latched fault: the motor never enabled;
- :mod:`.camera`: the camera's frames against its calibration, one saved;
- :mod:`.machine`: this machine's real-time rights and its clock.

May import: ``hardware``, ``vision``, ``control``, :mod:`twin.files`,
:mod:`twin.plants` (the scene's devices), :mod:`twin.case` (the path's start). Not the
run, the campaigns or the command line.
"""
