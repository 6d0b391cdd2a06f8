"""Benchmark groups of ``python -m rfl.bench`` that would not fit in ``rfl/bench.py``."""
