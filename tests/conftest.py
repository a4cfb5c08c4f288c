"""Test session set-up: one numba thread per test process.

The suite runs under pytest-xdist with one worker per core (``pytest -n 2``); one thread each
keeps the cores busy without oversubscription (numba's parallel launches are slow on a busy
core). Tests assert physics, never timings.
"""
import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
