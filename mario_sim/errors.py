"""Errors of the digital twin."""

from __future__ import annotations


class SimConfigError(ValueError):
    """A twin parameter is invalid (the message quotes it)."""


class ModelBuildError(RuntimeError):
    """The MuJoCo model could not be generated from the URDF and world."""


class LockstepStalledError(RuntimeError):
    """A lockstep stream kept lapsing: a consumer stopped answering the twin's samples."""
