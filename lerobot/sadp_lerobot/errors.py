"""The one error type: its message names the file, feature or field at fault, in one line."""


class SadpLerobotError(Exception):
    """A training set, dataset or output that cannot be converted."""
