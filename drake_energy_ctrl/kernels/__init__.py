"""Compiled (numba) kernels for the per-tick numerics of eq. (2)."""
