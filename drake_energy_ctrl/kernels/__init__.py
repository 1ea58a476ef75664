"""Compiled (numba) kernels of the per-tick numerics; each has the numpy form it is checked against."""
