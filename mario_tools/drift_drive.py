"""The drift corrector in drives and graphs: which nodes a camera drive adds, and options.

``mario drive --camera ...`` runs the corrector (/vo/odom_corrected, the shipped default
model unless ``--drift-model``) and its Filtered stage (``vo_smoother``: the
svo_filtered.yaml EKF over the corrected VO, /vo/odom_filtered), so the drive's JSON has
``vo_corrected`` and ``vo_corrected_filtered`` beside ``vo``. ``--no-drift`` leaves both out.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

#: Launch-file keys of the corrector and of its EKF smoothing stage (launch_files/sim.yaml).
DRIFT_NODES = ("drift", "vo_smoother")


def add_drive_arguments(parser: argparse.ArgumentParser) -> None:
    """The drive's drift-corrector options."""
    parser.add_argument("--drift-model", default=None, metavar="MODEL",
                        help="drift corrector model file (default: the one shipped in "
                             "mario_drift/models)")
    parser.add_argument("--no-drift", action="store_true",
                        help="camera drives without the drift corrector and its Filtered stage")


def drive_nodes(args: argparse.Namespace, camera: bool) -> tuple[dict[str, Any], list[str],
                                                                   list[str]]:
    """(parameter overrides, launch keys to enable, launch keys to disable) for a drive."""
    if not camera or getattr(args, "no_drift", False):
        return {}, [], list(DRIFT_NODES)
    overrides: dict[str, Any] = {}
    if getattr(args, "drift_model", None):
        overrides["drift.model_file"] = str(Path(args.drift_model).resolve())
    return overrides, list(DRIFT_NODES), []
