"""Benchmarks of sweeps on Dask."""
