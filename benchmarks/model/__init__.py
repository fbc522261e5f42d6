"""Benchmarks of the model core and the plant: the step, each bundled box, temperatures, the offline CLI."""
