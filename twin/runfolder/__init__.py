"""The run folder's format: what ``twincell run`` writes and the report, the studies and
users' scripts read (:mod:`.layout`: the files, the CSV columns, summary.json written
whole; :mod:`.cells`: the CSV's numbers as text, compiled).

May import: numpy, numba and the standard library only: every other room reads or writes
run folders through it.
"""
