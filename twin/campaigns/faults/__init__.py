"""The fault campaign: each fault class injected into the lockstep run at each point
(:mod:`.campaign`), and its page, ``faults.html`` (:mod:`.page`)."""
