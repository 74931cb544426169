"""Benchmarks (`make bench`): slow, large and timing work, never part of `make test`."""
