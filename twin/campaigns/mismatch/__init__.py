"""The model-error campaign: the system case over N draws of ``[twin.mismatch]``
(:mod:`.campaign`), and its histogram, ``mismatch.png`` (:mod:`.page`)."""
