"""The experiment files: <name>_dppo.py each defines one ``EXPERIMENT`` (``sajax.experiment.load(name)``) and runs
it from the command line; the others are analysis tools run as scripts."""
