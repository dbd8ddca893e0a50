"""scripts/figures.py: every drive's field variant is the same command under the preset,
and the table shows an ideal and a field column from the saved runs."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _figures():
    spec = importlib.util.spec_from_file_location("figures", ROOT / "scripts" / "figures.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["figures"] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def _without_repeat(argv: tuple[str, ...]) -> tuple[str, ...]:
    if "--repeat" not in argv:
        return argv
    i = argv.index("--repeat")
    return argv[:i] + argv[i + 2:]


def test_field_variants_add_only_the_preset_and_have_their_own_runs():
    figures = _figures()
    stems = set()
    for row in figures.DRIVES:
        frow = row.field_row()
        if frow is None:
            continue
        assert frow.argv.count("--conditions") == 1 and "field" in frow.argv, frow.argv
        assert "--conditions" not in row.argv, row.name
        # the same drive: the ideal command with the preset added (repeats may be fewer)
        assert _without_repeat(frow.argv) == _without_repeat(figures.with_field(row.argv))
        assert frow.stem.endswith("_field")
        stems.add(frow.stem)
    assert {"mixed_field", "rectangle_25x15_field", "orchard_vga_field"} <= stems


def _save_runs(tmp_path, dated: dict[str, str], result: dict) -> None:
    """tmp_path/runs/STEM.json for each stem, measured at its date, all with ``result``."""
    runs = tmp_path / "runs"
    runs.mkdir()
    for stem, date in dated.items():
        saved = {"command": ["mario"], "wall_s": 1.0, "load_before": [0, 0, 0],
                 "machine": {"date_utc": date}, "result": result}
        (runs / f"{stem}.json").write_text(json.dumps(saved))


def test_table_has_a_field_column_and_says_what_was_not_measured(tmp_path):
    figures = _figures()
    runs = tmp_path / "runs"
    runs.mkdir()
    saved = {"command": ["mario"], "wall_s": 1.0, "load_before": [0, 0, 0],
             "machine": {"date_utc": "today"}}
    for stem, drift in (("rectangle_25x15", 0.67), ("rectangle_25x15_field", 7.6)):
        result = {"wheel_odom": {"err_2d_pct": drift}, "fused": {"err_2d_pct": drift / 2}}
        (runs / f"{stem}.json").write_text(json.dumps({**saved, "result": result}))
    text, figs = figures.table(tmp_path, quick=False, sections=["drives"])
    row = next(line for line in text.splitlines()
               if line.startswith("| `mario drive --route rectangle:25x15 --speed 0.25` "))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[2:4] == ["0.67 % / 0.34 %", "7.60 % / 3.80 %"]
    assert "ideal | field" in text
    assert "not measured in this run (`scripts/figures.py --row orchard_vga_field`) " \
           "(`--repeat 3`)" in text
    assert set(figs) == {"rectangle_25x15", "rectangle_25x15_field"}


def test_a_camera_cell_measured_before_the_camera_defaults_changed_says_so(tmp_path):
    figures = _figures()
    result = {"vo": {"err_2d_pct": 0.3, "err_3d_pct": 0.5}, "fused": {"err_2d_pct": 0.2},
              "wheel_odom": {"err_2d_pct": 0.6}}
    _save_runs(tmp_path, {"rectangle_25x15_vga": "2026-12-22 14:35 UTC",
                          "rectangle_25x15_vga_field": "2026-12-24 03:00 UTC",
                          "rectangle_25x15_vga_f2f": "2026-12-22 14:35 UTC",
                          "rectangle_25x15": "2026-12-16 18:15 UTC"}, result)
    text, _ = figures.table(tmp_path, quick=False, sections=["drives"])
    lines = text.splitlines()

    def row(start: str) -> str:
        return next(line for line in lines if line.startswith(f"| `mario {start}` "))

    old = row("drive --route rectangle:25x15 --speed 0.25 --camera vga")
    assert old.count("before the 24 Dec camera defaults") == 1  # the ideal cell, not the field
    assert "(2026-12-22 14:35 UTC, before the 24 Dec camera defaults)" in old
    # the old settings spelled out, and a drive without the camera, are not marked
    mark = "before the 24 Dec camera defaults"
    assert mark not in row("drive --route rectangle:25x15 --speed 0.25 --camera vga --set "
                           "vo.keyframe_max_frames=1 --set vo.max_features=2 --fusion "
                           "svo_wo_imu_rl")
    assert mark not in row("drive --route rectangle:25x15 --speed 0.25")


def test_a_drive_measured_before_the_twin_physics_changed_says_so(tmp_path):
    """Every drive's figures moved with the integrator change: an older drive cell says it
    was measured before, a newer one does not, and a data row (not a drive) never does."""
    figures = _figures()
    before, after = "2026-12-24 16:40 UTC", "2026-12-24 23:00 UTC"
    assert before < figures.TWIN_PHYSICS_SINCE < after
    result = {"wheel_odom": {"err_2d_pct": 0.6}, "fused": {"err_2d_pct": 0.2},
              "kitti": {"t_err_pct": 0.66}}
    _save_runs(tmp_path, {"rectangle_25x15": before, "rectangle_25x15_field": after,
                          "kitti": before}, result)
    text, _ = figures.table(tmp_path, quick=False, sections=["drives", "data"])
    line = next(ln for ln in text.splitlines()
                if ln.startswith("| `mario drive --route rectangle:25x15 --speed 0.25` "))
    mark = "before the twin's 24 Dec integrator change"
    assert line.count(mark) == 1  # the ideal cell; the field cell is newer
    assert f"(2026-12-24 16:40 UTC, {mark})" in line
    kitti = next(ln for ln in text.splitlines() if ln.startswith("| `mario vo-eval "))
    assert mark not in kitti


def test_a_fused_figure_measured_before_the_wheel_covariance_default_says_so(tmp_path):
    """The slip covariance's default moved fused figures only: a fused cell measured before
    it says so; a cell without the fusion's output (tracking), or one whose command sets the
    gain itself, does not."""
    figures = _figures()
    before = "2026-12-24 23:30 UTC"
    assert figures.TWIN_PHYSICS_SINCE < before < figures.WHEEL_COVARIANCE_SINCE
    result = {"wheel_odom": {"err_2d_pct": 0.6}, "vo": {"err_2d_pct": 0.1},
              "fused": {"err_2d_pct": 0.2},
              "tracking": {"vx_pct": 1.0, "vy_pct": 1.2, "wz_pct": 1.9}}
    _save_runs(tmp_path, dict.fromkeys(("rectangle_25x15", "mixed", "camera_slip_off"), before),
               result)
    text, _ = figures.table(tmp_path, quick=False, sections=["drives"])
    mark = "before the 25 Dec wheel covariance default"

    def line(start: str) -> str:
        return next(ln for ln in text.splitlines() if ln.startswith(start))

    assert mark in line("| `mario drive --route rectangle:25x15 --speed 0.25` ")
    assert mark not in line("| `mario drive --route mixed --repeat 5` ")
    assert mark not in line("| `mario drive --route rectangle:10x8 --seed 21 --camera vga "
                            "--set base.odom_var_slip_gain=0` ")


def test_a_fused_camera_figure_measured_before_vos_rate_bias_change_says_so(tmp_path):
    """The VO rate-bias change moved the camera files' fused figures only: a fused camera
    cell measured before it says so; a camera-less cell, or one on another fusion file,
    does not, and neither does a cell measured after it."""
    figures = _figures()
    before = "2026-12-25 03:00 UTC"
    assert figures.WHEEL_COVARIANCE_SINCE < before < figures.VO_RATE_BIAS_SINCE
    result = {"wheel_odom": {"err_2d_pct": 0.6}, "vo": {"err_2d_pct": 0.1, "err_3d_pct": 0.3},
              "fused": {"err_2d_pct": 0.2}}
    _save_runs(tmp_path, {"rectangle_25x15_vga": before, "rectangle_25x15": before,
                          "rectangle_25x15_vga_f2f": before,
                          "camera_slip": "2026-12-25 05:00 UTC"}, result)
    text, _ = figures.table(tmp_path, quick=False, sections=["drives"])
    mark = "before the 25 Dec VO rate-bias change"

    def line(start: str) -> str:
        return next(ln for ln in text.splitlines() if ln.startswith(start))

    assert f"(2026-12-25 03:00 UTC, {mark})" in line(
        "| `mario drive --route rectangle:25x15 --speed 0.25 --camera vga` ")
    assert mark not in line("| `mario drive --route rectangle:25x15 --speed 0.25` ")
    assert mark not in line("| `mario drive --route rectangle:25x15 --speed 0.25 --camera vga "
                            "--set vo.keyframe_max_frames=1")
    assert mark not in line("| `mario drive --route rectangle:10x8 --seed 21 --camera vga --set "
                            "base.odom_var_slip_gain=30` ")
