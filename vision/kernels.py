"""numba's cache of the vision's compiled kernels, kept true to their sources
(:mod:`control.kernel_cache`): imported first by the package, before any kernel is
defined. (refine's kernel is compiled with resample's sampler, and numba alone would
keep a cached one made of resample's old code.)"""

from pathlib import Path

from control import kernel_cache

kernel_cache.refresh(Path(__file__).resolve().parent)
