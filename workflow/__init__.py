"""hopperflow workflow: study manifests, dask execution, per-task datasets, the cube, analysis, CLI."""

__version__ = "0.1.0"

from .data import accessor  # noqa: F401,E402  (registers the Dataset.hopper accessor)
