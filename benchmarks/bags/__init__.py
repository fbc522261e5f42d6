"""Benchmarks of reading bags back."""
