"""Numba kernels of the DEM engine: arrays and scalars in, no Python objects, cache=True."""
