"""Benchmarks behind `seek bench ...`."""
