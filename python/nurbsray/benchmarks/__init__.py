"""Benchmark scripts (not tests): run e.g. ``python -m nurbsray.benchmarks.eval_bench``."""
