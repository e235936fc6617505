"""Batch stereo products: many pairs, each pair's export one task on Dask distributed (Qt-free).

- :mod:`apdesk.batch.jobs` — what a batch is made of: one :class:`~apdesk.batch.jobs.PairJob` per pair (from a
  ``LIST.txt`` of pair projects or from a block project), the products and their export options.
- :mod:`apdesk.batch.manifest` — the content key of a pair's inputs and settings and the manifest in the output
  folder that lets a re-run skip the pairs already done.
- :mod:`apdesk.batch.engine` — :func:`~apdesk.batch.engine.run_batch`: a local cluster of processes or an
  existing scheduler, one task per pair calling :func:`apdesk.export.pipeline.run_export` (the code path of
  ``apdesk export``), progress, cancel, and the clean-up of interrupted pairs.
- :mod:`apdesk.batch.worker_host` — the local workers: one host process holding the task code (a fork of the
  batch's process where it can be, else a new interpreter started first) forks the Dask workers, restarting the
  dead ones.
- :mod:`apdesk.batch.progress` — the counts and rate both the terminal bar and the dialog show.

``apdesk batch`` (:mod:`apdesk.cli.batch`) and Tools ▸ Batch products… (:mod:`apdesk.qt.batch_dialog`) are thin
callers of :func:`~apdesk.batch.engine.run_batch`.
"""
