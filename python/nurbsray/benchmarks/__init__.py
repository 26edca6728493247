"""Benchmark scripts (run with ``python -m nurbsray.benchmarks.<name>`` or ``nurbsray bench``)."""
