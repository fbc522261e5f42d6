"""Benchmarks of gearbox_sim and the example controller node: tick work, lateness, latency, CPU, faults, the middleware."""
