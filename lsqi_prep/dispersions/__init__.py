"""Dispersed (Monte Carlo) model sets: one manifest, one table per dispersion.

- :mod:`.index`: the ``index.json`` layout (written by the batch, read by the runtime)
- :mod:`.tasks`: the pure work of one dispersion, picklable in and out
- :mod:`.engines`: in-process, local process pool, Dask cluster
- :mod:`.worker`: what a worker needs before its first task (imported where workers start)
- :mod:`.heap`: the C heap a task runs with on workers tuned to hand memory back at once
- :mod:`.batch`: the coordinator (joint gridpoints, the tasks, the index)

The check's dispersion view (spread, swaps and outliers across dispersions) is
:mod:`lsqi_prep.check.dispersions`.
"""
