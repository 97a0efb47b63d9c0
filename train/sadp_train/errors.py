"""Errors that `sadp-train` reports as one clear line."""


class SadpTrainError(RuntimeError):
    """Base class of every expected failure (bad input, failed verification)."""


class DatasetError(SadpTrainError):
    """The training set is missing, malformed or inconsistent; the message names the fault."""


class ExportError(SadpTrainError):
    """An exported graph disagrees with PyTorch, or a bundle cannot be written."""
