"""Benchmark suites of `hyvol bench`; shared helpers live in _common.py."""
