"""Errors the user can fix: the command line prints them as one line instead of a traceback."""


class InputError(ValueError):
    """A bad config value, argument combination, run directory or demo file, with what to do in one line."""
