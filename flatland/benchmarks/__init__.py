"""Benchmarks behind ``flatland bench`` (figures printed, never asserted)."""
