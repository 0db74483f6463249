"""Baselines the paper compares against that need more than a tempo range (DemoSpeedup)."""
