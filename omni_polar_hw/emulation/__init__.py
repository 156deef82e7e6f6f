"""Emulated hardware for tests and benchmarks: register-level cards, a serial board."""
