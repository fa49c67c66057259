"""Monte-Carlo and grid sweeps: sweep files, the crash-safe results store, local and Dask
execution, exports and reports."""

from .runner import compute_batch, run_sweep
from .spec import SweepSpec, load_sweep
from .store import Store

__all__ = ["SweepSpec", "load_sweep", "run_sweep", "compute_batch", "Store"]
