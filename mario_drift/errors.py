"""Errors of the drift corrector: each message names the bad value or file."""

from __future__ import annotations


class DriftError(Exception):
    """Base class of mario_drift's errors."""


class ModelFileError(DriftError):
    """A model file that is missing, unreadable, of another format or inconsistent."""


class DatasetError(DriftError):
    """Inputs that cannot make a dataset (too few frames, no overlap with ground truth)."""


class TrainingError(DriftError):
    """Training asked for something impossible (no samples, bad options)."""
