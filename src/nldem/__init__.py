"""nldem: the non-local bonded discrete element method (Celigueta et al., CPM 7, 2020).

SI units throughout; stresses positive in tension; float64 state; int64 indices.
"""
__version__ = "0.1.0"

INDEX = "int64"  # the one integer dtype for every index array (keeps numba caches hitting)
