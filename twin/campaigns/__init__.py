"""Campaigns: many runs of a scene, each a task on an executor, and a page of what they
found.

- :mod:`.executors`: a local process pool or a Dask cluster, and the runner that runs a
  task again where its worker died;
- :mod:`.faults`: the fault campaign (``twincell faults``) and its page;
- :mod:`.mismatch`: the model-error draws (``twincell mismatch``) and their histogram;
- :mod:`.studies`: the cell's layout searched with Optuna (``twincell study``).

May import: the run through :mod:`twin`'s public names (:func:`twin.run_scene`,
:func:`twin.run_case`), :mod:`twin.files`, :mod:`twin.plants`, :mod:`twin.runfolder`,
:mod:`twin.report`. Not the command line.
"""
