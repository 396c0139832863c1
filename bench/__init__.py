"""Benchmarks: the fixed instance suite, run side by side in the paper and default formulations."""
