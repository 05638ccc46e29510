"""Packed segment layout shared by the path classes and the numba kernels (constants only,
so the kernels freeze them at compile time and the classes import without numba)."""

KIND_POLY = 0
KIND_ARC = 1
MAX_DEG = 5  # number of polynomial coefficients (degree ≤ 4)
