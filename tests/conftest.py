"""Test session set-up."""

import os

# the thread-count test compares 1 and 2 threads, also on a machine with one core
os.environ.setdefault("NUMBA_NUM_THREADS", "2")
