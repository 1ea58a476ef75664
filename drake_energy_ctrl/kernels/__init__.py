"""Compiled (numba) kernels of the per-tick numerics of eq. (2)."""
