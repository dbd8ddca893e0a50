"""Reproduce the drift model shipped in mario_drift/models/default.json (one command).

    uv run python scripts/train_default_drift_model.py [--bags out/drift_default]
        [--conditions field] [--out mario_drift/models/default.json]

Records the training drives with ``mario drive --camera vga --record`` (skipped when the bag
is already there; same routes and seeds as the shipped model), then trains with
``mario train-drift`` (RBF, per-increment target: of the four kind x target pairs the one with
the lowest validation RMSE) and the last drive as validation. The test
drives of docs/drift.md (other routes and seeds) are never used here.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

#: name: drive arguments (short: camera drives cost ~0.1-0.4 s of CPU per stereo pair)
DRIVES: dict[str, list[str]] = {
    "train_rect_10x6_s11": ["--route", "rectangle:10x6", "--seed", "11"],
    "train_rect_12x8_s12": ["--route", "rectangle:12x8", "--seed", "12"],
    "train_orchard_15x3_s13": ["--route", "orchard-loop:15x3", "--seed", "13"],  # validation
}
KIND = "rbf"  # lowest validation RMSE of the four (docs/drift.md, Table 7.2)
TARGET = "increment"


def main() -> int:
    """Record what is missing, then train."""
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--bags", default="out/drift_default", help="where the drives are recorded")
    p.add_argument("--conditions", default=None, help="drive conditions (e.g. field)")
    p.add_argument("--out", default="mario_drift/models/default.json")
    a = p.parse_args()
    root = Path(a.bags)
    root.mkdir(parents=True, exist_ok=True)
    bags = []
    for name, args in DRIVES.items():
        bag = root / name
        bags.append(str(bag))
        if bag.exists():
            print(f"{bag}: recorded already", file=sys.stderr)
            continue
        cmd = [sys.executable, "-m", "mario_tools.cli", "drive", *args, "--speed", "0.5",
               "--camera", "vga", "--no-drift", "--record", str(bag), "--no-report"]
        if a.conditions:
            cmd += ["--conditions", a.conditions]
        print(" ".join(cmd), file=sys.stderr)
        subprocess.run(cmd, check=True)
    cmd = [sys.executable, "-m", "mario_tools.cli", "train-drift", *bags, "--val", bags[-1],
           "--model", KIND, "--target", TARGET, "--out", a.out]
    print(" ".join(cmd), file=sys.stderr)
    return subprocess.run(cmd, check=False).returncode


if __name__ == "__main__":
    sys.exit(main())
