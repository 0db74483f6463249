"""The benchmark scripts (run as ``python benchmarks/<name>.py``); a package so that tests import them."""
