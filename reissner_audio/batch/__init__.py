"""Batch rendering at scale: a TOML spec of preset × overrides × grid, rendered on
dask.distributed into a folder with a manifest (``reissner-audio batch``, docs/batch.md).

Layer: above engine, presets and studies; only the CLI imports it. dask is imported
only when a batch runs (the optional extra ``[batch]``).
"""
from .jobs import Job, expand_jobs
from .run import BatchReport, MissingEngineError, render_batch
from .spec import BatchSpec, load_spec, parse_spec, with_set

__all__ = ["BatchSpec", "BatchReport", "Job", "MissingEngineError", "expand_jobs", "load_spec", "parse_spec", "render_batch", "with_set"]
