"""swarmctl: MAVLink swarm orchestration (see README.md)."""
from importlib.metadata import PackageNotFoundError, version as _dist_version

from .kernel_cache import use_versioned_cache

use_versioned_cache()        # before any kernel module imports numba (swarmctl/kernel_cache.py)

try:
    __version__ = _dist_version("swarmctl")
except PackageNotFoundError:   # run from a source tree that was not installed
    __version__ = "unknown"
