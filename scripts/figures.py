"""Regenerate the README's "Measured figures" tables: run every command, write the table.

    uv run python scripts/figures.py                      # everything (hours on 2 cores)
    uv run python scripts/figures.py --only drives        # one section (drives, data, benches)
    uv run python scripts/figures.py --row mixed --force  # one row again
    uv run python scripts/figures.py --row mixed_field    # a drive's field-conditions twin
    uv run python scripts/figures.py --quick              # short stand-ins: checks the script
    uv run python scripts/figures.py --write-readme       # also replace README's table block

Each command runs as ``uv run mario ... --json`` (the README's own form) in a subprocess;
its JSON goes to OUT/runs/NAME.json, so an interrupted run resumes where it stopped (a
command whose JSON is there is not run again unless --force). Figures that spread run
``--repeat N`` and are shown as median [min, max]. OUT/figures.md is the table the README
embeds between its ``figures:begin``/``figures:end`` markers and OUT/figures.json holds
every figure with the machine, date and load it was measured under.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
BEGIN, END = "<!-- figures:begin -->", "<!-- figures:end -->"


@dataclass(frozen=True)
class Row:
    """One table row: a command, how to read its figure from the JSON, the thesis column."""

    name: str                      # file stem under OUT/runs
    argv: tuple[str, ...]          # after `mario`, without --json
    figure: str                    # what the MARIO column shows
    read: Callable[[dict[str, Any]], str]
    thesis: str = "–"
    quick: tuple[str, ...] | None = None  # stand-in argv for --quick (None: skipped)
    shown: str | None = None       # the command as the table prints it (default: argv)
    extra: tuple[str, ...] = field(default_factory=tuple)  # argv the table leaves out
    runs_as: str | None = None     # another row's file stem: same command, read again
    #: the same figure under ``--conditions field`` (drives only): True = the same argv with
    #: the preset added; a tuple = that argv (fewer repeats where a run is long)
    field_variant: bool | tuple[str, ...] = False
    #: the figure includes the fusion's output (so a change of the fusion's defaults moves it)
    fused: bool = False

    @property
    def stem(self) -> str:
        """The saved run this row reads (OUT/runs/STEM.json)."""
        return self.runs_as or self.name

    def field_row(self) -> Row | None:
        """The row's ``field`` twin: its own saved run (STEM_field), same figure reader."""
        if self.field_variant is False:
            return None
        argv = (self.field_variant if isinstance(self.field_variant, tuple)
                else with_field(self.argv))
        return Row(f"{self.name}_field", argv, self.figure, self.read, self.thesis,
                   runs_as=f"{self.runs_as}_field" if self.runs_as else None, fused=self.fused)


def with_field(argv: tuple[str, ...]) -> tuple[str, ...]:
    """A drive's argv with ``--conditions field`` before its output options."""
    cut = argv.index("--no-report") if "--no-report" in argv else len(argv)
    return (*argv[:cut], "--conditions", "field", *argv[cut:])


def _get(d: Any, path: str) -> Any:
    for part in path.split("."):
        d = d.get(part) if isinstance(d, dict) else None
    return d


def _fmt(value: Any, unit: str = "", digits: int = 2) -> str:
    """A figure; {median, min, max} as 'median [min, max]'."""
    if isinstance(value, dict) and "median" in value:
        return (f"{value['median']:.{digits}f} [{value['min']:.{digits}f}, "
                f"{value['max']:.{digits}f}]{unit}")
    if isinstance(value, int | float):
        return f"{value:.{digits}f}{unit}"
    return "–"


def _join(*parts: str) -> str:
    return " / ".join(parts)


def _latency(d: dict[str, Any], mode: str, to: str) -> str:
    """``mario bench latency``: median / p95 ms of one mode's path."""
    return _join(_fmt(_get(d, f"{mode}.{to}.median_ms"), "", 1),
                 _fmt(_get(d, f"{mode}.{to}.p95_ms"), "", 1))


def _agree(d: dict[str, Any], *keys: str) -> str:
    """Same-seed agreement: largest relative min-max gap of the figures, percent."""
    gaps = []
    for key in keys:
        v = _get(d, key)
        if isinstance(v, dict) and v.get("median"):
            gaps.append(abs(v["max"] - v["min"]) / abs(v["median"]) * 100)
    return f"{max(gaps):.3f} % apart" if gaps else "–"


def _kitti_spread(d: dict[str, Any]) -> str:
    """``vo-eval --seeds``: t_err % / aligned ATE m, each median [min, max]."""
    return _join(_fmt(_get(d, "kitti.t_err_pct"), "", 3),
                 _fmt(_get(d, "ate_rmse_aligned_m"), " m", 3))


def _hd720(d: dict[str, Any]) -> str:
    """HD720 drive: VO frames / pairs rendered; real-time factor; VO 2-D drift %. Repeated
    (``each``): the frames of the first run and how many runs got every pair to VO."""
    runs = d.get("each") or [d]
    frames = f"{_get(runs[0], 'vo_frames.total')} / {_get(runs[0], 'vo_frames.pairs_rendered')}"
    if len(runs) > 1:
        whole = sum(_get(r, "vo_frames.total") == _get(r, "vo_frames.pairs_rendered")
                    for r in runs)
        frames += f" (every pair in {whole} of {len(runs)} runs)"
    return f"{frames}; {_fmt(d.get('sim_rtf'), '', 2)}; {_fmt(_get(d, 'vo.err_2d_pct'), ' %', 3)}"


SHORT = ("drive", "--route", "rectangle:2x1")
#: the camera loop under field conditions: three seeds, not five (each run is ~15 min here)
ORCHARD_VGA_FIELD = ("drive", "--route", "orchard-loop", "--camera", "vga", "--conditions",
                     "field", "--repeat", "3", "--no-report")

DRIVES = (
    Row("default_same_seed", ("drive", "--repeat", "2", "--same-seed", "--no-report"),
        "two same-seed runs of the default drive: largest gap of WO / fused drift, tracking",
        lambda d: _agree(d, "wheel_odom.rmse_2d_m", "fused.rmse_2d_m", "tracking.vx_pct",
                         "tracking.wz_pct"), "issue floor 0.1 %",
        quick=(*SHORT, "--repeat", "2", "--same-seed", "--no-report"), field_variant=True,
        fused=True),
    Row("rectangle_6x4", ("drive", "--route", "rectangle:6x4", "--speed", "0.5", "--no-report"),
        "distance, sim time, real-time factor",
        lambda d: f"{_fmt(d.get('distance_m'), ' m', 1)}, {_fmt(d.get('duration_s'), ' s', 1)}, "
                  f"{_fmt(d.get('sim_rtf'), '', 2)}", quick=None, field_variant=True),
    Row("mixed", ("drive", "--route", "mixed", "--repeat", "5", "--no-report"),
        "velocity tracking v_x / v_y / θ̇ (Table 4.1), %, seeds 0-4",
        lambda d: _join(*(_fmt(_get(d, f"tracking.{k}")) for k in ("vx_pct", "vy_pct",
                                                                     "wz_pct"))),
        "4.36 / 1.39 / 5.99 % (real robot 7.38 / 3.34 / 13.29 %)",
        quick=None, field_variant=True),
    Row("rectangle_25x15", ("drive", "--route", "rectangle:25x15", "--speed", "0.25",
                            "--no-report"),
        "wheel odometry / WO + IMU 2-D drift, % of distance",
        lambda d: _join(_fmt(_get(d, "wheel_odom.err_2d_pct"), " %"),
                        _fmt(_get(d, "fused.err_2d_pct"), " %")),
        "real WO 11.8 %", quick=None, field_variant=True, fused=True),
    Row("orchard_vga", ("drive", "--route", "orchard-loop", "--camera", "vga", "--repeat", "5",
                        "--no-report"),
        "WO / stereo VO / SVO+WO+IMU 2-D drift, %, seeds 0-4 (field 0-2)",
        lambda d: _join(*(_fmt(_get(d, f"{k}.err_2d_pct"), " %") for k in ("wheel_odom", "vo",
                                                                            "fused"))),
        "SVO_ANFIS-Filtered + WO + IMU 0.99 % (1.63 m)",
        quick=None, field_variant=ORCHARD_VGA_FIELD, fused=True),
    Row("orchard_vga_3d", ("drive", "--route", "orchard-loop", "--camera", "vga", "--repeat",
                           "5", "--no-report"),
        "VO 3-D drift %, max 2-D error of the fusion m (same runs)",
        lambda d: _join(_fmt(_get(d, "vo.err_3d_pct"), " %"), _fmt(_get(d, "fused.max_2d_m"),
                                                                   " m")),
        "3-D 0.8 %, max 3.77 m",
        quick=None, runs_as="orchard_vga", field_variant=ORCHARD_VGA_FIELD, fused=True),
    Row("orchard_vga_same_seed", ("drive", "--route", "orchard-loop:20x3", "--camera", "vga",
                                  "--repeat", "2", "--same-seed", "--no-report"),
        "two same-seed camera runs: gap of VO / fused 2-D RMSE",
        lambda d: _agree(d, "vo.rmse_2d_m", "fused.rmse_2d_m"), "issue floor 1 %",
        quick=None, fused=True),
    Row("orchard_gps", ("drive", "--route", "orchard-loop", "--gps", "sky_view", "--no-report"),
        "sky-view GPS (docs/fusion.md): fix / RTK fraction; fused max 2-D error, m; worst "
        "error where an alley is left (dead-reckoned), m; worst once the headland's RTK "
        "is back, m",
        lambda d: f"{_fmt(_get(d, 'gps.fix_fraction'))} / {_fmt(_get(d, 'gps.rtk_fraction'))}; "
                  f"{_fmt(_get(d, 'fused.max_2d_m'), ' m')}; "
                  f"{_fmt(_get(d, 'row_ends.max_error_m'), ' m')}; "
                  f"{_fmt(_get(d, 'row_ends.max_rtk_error_m'), ' m', 3)}",
        "1 m at the end of a 100 m row is acceptable; issue floors 0.5 m everywhere, 0.15 m "
        "where each alley is left (with the camera, field)", quick=None, field_variant=True,
        fused=True),
    Row("rectangle_25x15_vga", ("drive", "--route", "rectangle:25x15", "--speed", "0.25",
                                "--camera", "vga", "--no-report"),
        "VO 2-D / 3-D drift; SVO+WO+IMU 2-D, %",
        lambda d: f"{_fmt(_get(d, 'vo.err_2d_pct'))} / {_fmt(_get(d, 'vo.err_3d_pct'))}; "
                  f"{_fmt(_get(d, 'fused.err_2d_pct'))}",
        "libviso2 8.1 %, with IMU 1.3 % (Table 6.3: 1.09 m)", quick=None, field_variant=True,
        fused=True),
    Row("rectangle_25x15_vga_rtf", ("drive", "--route", "rectangle:25x15", "--speed", "0.25",
                                    "--camera", "vga", "--no-report"),
        "the same drive: real-time factor / VO ms per frame inside the drive, median",
        lambda d: _join(_fmt(d.get("sim_rtf"), "", 2),
                        _fmt(_get(d, "vo_ms_per_frame.median"), " ms", 1)),
        "issue 12 floor: real-time factor ≥ 1.5", quick=None, runs_as="rectangle_25x15_vga",
        field_variant=True),
    Row("rectangle_25x15_vga_f2f", ("drive", "--route", "rectangle:25x15", "--speed", "0.25",
                                    "--camera", "vga", "--set", "vo.keyframe_max_frames=1",
                                    "--set", "vo.max_features=2", "--fusion", "svo_wo_imu_rl",
                                    "--no-report"),
        "the same with the camera defaults until 24 Dec: VO frame to frame, 2 matches per "
        "bucket (libviso2's), robot_localization's fusion only (docs/vo.md, *Keyframes*): VO "
        "2-D / 3-D drift; SVO+WO+IMU 2-D, %",
        lambda d: f"{_fmt(_get(d, 'vo.err_2d_pct'), '', 3)} / "
                  f"{_fmt(_get(d, 'vo.err_3d_pct'), '', 3)}; "
                  f"{_fmt(_get(d, 'fused.err_2d_pct'))}",
        "issue 12 floor: 0.7 × 0.20 / 0.86 % = 0.14 / 0.60 %", quick=None, fused=True),
    # the real-time factor spreads from run to run (0.50-0.65 on two days): three runs, one seed
    Row("hd720_6x4", ("drive", "--route", "rectangle:6x4", "--camera", "hd720", "--repeat", "3",
                      "--same-seed", "--no-report"),
        "HD720 through the graph, three runs: VO frames / pairs rendered; real-time factor; VO "
        "2-D drift",
        _hd720, "issue 12 floor: every pair, real-time factor ≥ 0.5", quick=None),
    Row("hd720_6x4_msaa0", ("drive", "--route", "rectangle:6x4", "--camera", "hd720",
                            "--msaa", "0", "--repeat", "3", "--same-seed", "--no-report"),
        "the same without antialiasing (`--msaa 0`, docs/sim.md)", _hd720,
        "issue 12 floor: every pair, real-time factor ≥ 0.5", quick=None),
    Row("orchard_wo_imu", ("drive", "--route", "orchard-loop", "--no-report"),
        "WO / WO + IMU 2-D drift, % (the heading filter's two hypotheses about the wheels, "
        "docs/fusion.md)",
        lambda d: _join(_fmt(_get(d, "wheel_odom.err_2d_pct"), " %"),
                        _fmt(_get(d, "fused.err_2d_pct"), " %")),
        "never worse than WO (issue 13)", quick=None, field_variant=True, fused=True),
    Row("orchard_wo_imu_rl", ("drive", "--route", "orchard-loop", "--fusion", "wo_imu_rl",
                              "--no-report"),
        "the same with robot_localization's parameters only (`wo_imu_rl`, shipped until "
        "23 Dec; the wheels' twist since 25 Dec): WO / WO + IMU 2-D drift, %",
        lambda d: _join(_fmt(_get(d, "wheel_odom.err_2d_pct"), " %"),
                        _fmt(_get(d, "fused.err_2d_pct"), " %")),
        "never worse than WO (issue 13)", quick=None, field_variant=True, fused=True),
    Row("orchard_heading_bias", ("drive", "--route", "orchard-loop", "--fusion",
                                 "wo_imu_heading_bias", "--no-report"),
        "opt-in heading filter with bias states, one hypothesis (docs/fusion.md): WO / WO + IMU "
        "2-D drift, %",
        lambda d: _join(_fmt(_get(d, "wheel_odom.err_2d_pct"), " %"),
                        _fmt(_get(d, "fused.err_2d_pct"), " %")),
        "never worse than WO (issue 13)", quick=None, field_variant=True, fused=True),
    Row("camera_slip", ("drive", "--route", "rectangle:10x8", "--seed", "21", "--camera", "vga",
                        "--set", "base.odom_var_slip_gain=30", "--no-report"),
        "the wheel covariance that follows slip, gain 30 (the base's default since 25 Dec, "
        "docs/fusion.md): WO / VO / SVO+WO+IMU 2-D drift, %",
        lambda d: _join(_fmt(_get(d, "wheel_odom.err_2d_pct"), " %"),
                        _fmt(_get(d, "vo.err_2d_pct"), " %", 3),
                        _fmt(_get(d, "fused.err_2d_pct"), " %", 3)),
        "never worse than the best source (issue 13)", quick=None, field_variant=True,
        fused=True),
    Row("camera_slip_off", ("drive", "--route", "rectangle:10x8", "--seed", "21", "--camera",
                            "vga", "--set", "base.odom_var_slip_gain=0", "--no-report"),
        "the same drive with gain 0 (the default until 25 Dec)",
        lambda d: _join(_fmt(_get(d, "wheel_odom.err_2d_pct"), " %"),
                        _fmt(_get(d, "vo.err_2d_pct"), " %", 3),
                        _fmt(_get(d, "fused.err_2d_pct"), " %", 3)),
        "never worse than the best source (issue 13)", quick=None, field_variant=True,
        fused=True),
    Row("vo_kill", ("drive", "--route", "rectangle:10x6", "--speed", "0.4", "--camera", "vga",
                    "--kill", "vo@40", "--no-report"),
        "VO SIGKILLed at 40 s and respawned (docs/fusion.md, *Losing a source*): back after "
        "s sim / s wall; fused 2-D / 3-D RMSE, m",
        lambda d: f"{_fmt(_get(d, 'fault.back_after_s'))} / "
                  f"{_fmt(_get(d, 'fault.back_after_wall_s'), '', 1)}; "
                  f"{_fmt(_get(d, 'fused.rmse_2d_m'), '', 3)} / "
                  f"{_fmt(_get(d, 'fused.rmse_3d_m'), '', 3)} m",
        "issue floors: back within 5 s, 3-D within 1.5 × 2-D", quick=None, fused=True),
    Row("icr_sweep", ("drive", "--route", "icr-sweep", "--no-report"),
        "with avoidance: steering rate the base commanded (/joint_commands) / the servos "
        "did (/joint_states), rad/s (limit 6.3); smallest wheel speed sent / measured while "
        "the ICR crosses an axis, rad/s; yaw-rate tracking",
        lambda d: f"{_fmt(_get(d, 'singularity.max_sent_steer_rate_rad_s'))} / "
                  f"{_fmt(_get(d, 'singularity.max_measured_steer_rate_rad_s'))}; "
                  f"{_fmt(_get(d, 'singularity.min_sent_wheel_speed_rad_s'), '', 3)} / "
                  f"{_fmt(_get(d, 'singularity.min_measured_wheel_speed_rad_s'), '', 3)}; "
                  f"{_fmt(_get(d, 'tracking.wz_pct'), ' %')}",
        "Fig 5.7", quick=None, field_variant=True),
    Row("icr_sweep_off", ("drive", "--route", "icr-sweep", "--no-singularity-avoidance",
                          "--no-report"),
        "without avoidance: the same figures",
        lambda d: f"{_fmt(_get(d, 'singularity.max_sent_steer_rate_rad_s'))} / "
                  f"{_fmt(_get(d, 'singularity.max_measured_steer_rate_rad_s'))}; "
                  f"{_fmt(_get(d, 'singularity.min_sent_wheel_speed_rad_s'), '', 3)} / "
                  f"{_fmt(_get(d, 'singularity.min_measured_wheel_speed_rad_s'), '', 3)}; "
                  f"{_fmt(_get(d, 'tracking.wz_pct'), ' %')}",
        "Fig 5.7: wheel 2 stops without avoidance", quick=None, field_variant=True),
)

DATA = (
    Row("kitti", ("vo-eval", "../shared/data/kitti/KITTI_sequence_1"),
        "KITTI t_err % / r_err deg/m (5-50 m segments), ATE aligned m; t_err without the "
        "constant pitch / scale offset vo-eval fits (a diagnostic, docs/vo.md)",
        lambda d: _join(_fmt(_get(d, "kitti.t_err_pct")),
                        _fmt(_get(d, "kitti.r_err_deg_per_m"), "", 3),
                        _fmt(_get(d, "ate_rmse_aligned_m"), " m"))
        + "; " + _fmt(_get(d, "frame_offset.t_err_pct_without"), " %")
        + " (pitch " + _fmt(_get(d, "frame_offset.pitch_mrad"), " mrad", 1) + ", scale "
        + _fmt(_get(d, "frame_offset.scale"), "", 4) + ")",
        quick=("vo-eval", "../shared/data/kitti/KITTI_sequence_1", "--max-frames", "10")),
    Row("kitti_seeds", ("vo-eval", "../shared/data/kitti/KITTI_sequence_1", "--seeds", "5"),
        "the same over RANSAC seeds 0-4: t_err % / ATE aligned m, median [min, max]",
        _kitti_spread,
        "issue floor 0.45 % / 0.04 m",
        quick=("vo-eval", "../shared/data/kitti/KITTI_sequence_1", "--max-frames", "10",
               "--seeds", "2")),
    Row("kitti_huber", ("vo-eval", "../shared/data/kitti/KITTI_sequence_1", "--seeds", "5",
                        "--set", "final_huber_px=0.5"),
        "the same with the Huber-weighted final fit (opt-in, docs/vo.md)",
        _kitti_spread,
        "issue floor 0.45 % / 0.04 m",
        quick=("vo-eval", "../shared/data/kitti/KITTI_sequence_1", "--max-frames", "10",
               "--seeds", "2", "--set", "final_huber_px=0.5")),
)

BENCHES = (
    Row("bench_sim", ("bench", "sim"),
        "real-time factor: physics / graph free-running / graph in lockstep as drives run it",
        lambda d: _join(_fmt(d.get("rtf_physics"), "", 0), _fmt(d.get("rtf_graph"), "", 0),
                        _fmt(d.get("rtf_graph_lockstep"), "", 1)),
        "floor ≥ 20 with the graph",
        quick=None),
    Row("bench_base", ("bench", "base"),
        "µs per IK + FK; IK with fuzzy avoidance, one call / per command in a batch",
        lambda d: f"{_fmt(d.get('ik_fk_us'), '', 0)}; {_fmt(d.get('ik_avoid_us'), '', 0)} / "
                  f"{_fmt(d.get('ik_avoid_batch_us'), '', 1)}", "floors 200 / 20",
        quick=("bench", "base", "--calls", "50", "--batch", "50", "--repeats", "1")),
    Row("bench_vo", ("bench", "vo"),
        "ms per frame, median / p95, VGA; HD720 (twin frames); KITTI_sequence_1 (one core)",
        lambda d: _join(_fmt(_get(d, "vga.median_ms"), "", 1), _fmt(_get(d, "vga.p95_ms"),
                                                                     "", 1)) + "; HD720 " +
        _join(_fmt(_get(d, "hd720.median_ms"), "", 1), _fmt(_get(d, "hd720.p95_ms"), "", 1))
        + "; KITTI " + _join(_fmt(_get(d, "kitti_seq1.median_ms"), "", 1),
                             _fmt(_get(d, "kitti_seq1.p95_ms"), "", 1)),
        "libviso2 39.5, fovis 20.3 (Table 6.1); issue floors VGA 7.5, KITTI 16 (libviso2 "
        "20.6 on the issue's CPU, where this VO gave 13.8 on 22 Dec)",
        quick=None),
    Row("bench_fusion", ("bench", "fusion"), "µs per EKF predict + update",
        lambda d: _fmt(d.get("us_per_update"), "", 0), "floor 300",
        quick=("bench", "fusion", "--cycles", "100", "--repeats", "1")),
    Row("bench_replay", ("bench", "replay"),
        "small messages / s; VGA image stream, × real time (raw / PNG)",
        lambda d: f"{_fmt(d.get('small_msgs_per_s'), '', 0)}; "
                  f"{_fmt(d.get('vga_images_rtf'), '×', 0)} / {_fmt(d.get('vga_png_rtf'), '×', 0)}",
        "floors 5 000, 5×",
        quick=None),
    Row("bench_hw", ("bench", "hw"),
        "emulated devices on ptys at 115200 baud: HerkuleX RAM read round trip ms; loop Hz "
        "back to back (4 servos + 2 controllers); last command to wheels at rest s",
        lambda d: f"{_fmt(_get(d, 'round_trip.herkulex_ram_read.median_ms'))}; "
                  f"{_fmt(_get(d, 'sustained_loop.rate_hz'), ' Hz', 1)}; "
                  f"{_fmt(_get(d, 'stop.last_command_to_wheels_at_rest_s'), ' s', 3)}",
        "loop ≥ 50 Hz, watchdog 0.5 s", quick=None),
    Row("bench_latency", ("bench", "latency"),
        "wall ms from a /cmd_vel step to the base's /joint_commands, median / p95: base on its "
        "50 Hz timer; stepping on each command (the default); and to the twin's wheels "
        "reported moving (default)",
        lambda d: "; ".join(_latency(d, mode, to) for mode, to in (
            ("timer", "to_joint_commands"), ("on_cmd_vel", "to_joint_commands"),
            ("on_cmd_vel", "to_wheels"))),
        "issue 12: route → base → twin was 10–20 ms", quick=None),
    Row("bench_drift", ("bench", "drift"), "µs per drift-corrected VO frame (CPU)",
        lambda d: _fmt(d.get("us_per_frame"), "", 1), "floor 100", quick=None),
    Row("plot_singularity", ("plot", "singularity", "--out", "out/fig5"),
        "fuzzy vs exact disc border: mean / worst, q",
        lambda d: _join(_fmt(d.get("border_error_mean_over_q"), " q", 3),
                        _fmt(d.get("border_error_worst_over_q"), " q", 2)),
        "\"close to, not exactly on\"",
        quick=("plot", "singularity", "--out", "out/fig5", "--grid", "11")),
)

SECTIONS: dict[str, tuple[str, tuple[Row, ...]]] = {
    "drives": ("Drives on the twin (`uv run mario drive ... --json`)", DRIVES),
    "data": ("Real data (`../shared/data`)", DATA),
    "benches": ("Benchmarks (`uv run mario bench NAME --json`)", BENCHES),
}


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo (the same VM class has run on different CPUs,
    and a real-time factor follows the CPU), or "unknown"."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown"


def machine() -> dict[str, Any]:
    """Where and when: host, CPU count and model, Python, UTC date, load averages."""
    return {"host": platform.node(), "cpus": os.cpu_count(), "cpu_model": cpu_model(),
            "platform": platform.platform(), "python": platform.python_version(),
            "date_utc": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
            "load_1_5_15": [round(x, 2) for x in os.getloadavg()]}


def run_row(row: Row, out: Path, quick: bool, force: bool, timeout_s: float) -> dict | None:
    """Run one command (or reuse its saved JSON); the JSON, or None if it failed."""
    argv = row.quick if quick else row.argv
    if argv is None:
        return None
    path = out / "runs" / f"{row.stem}.json"
    if path.exists() and not force:
        return json.loads(path.read_text())["result"]
    cmd = [sys.executable, "-m", "mario_tools.cli", *argv, "--json"]
    print(f"figures: {' '.join(['mario', *argv, '--json'])}", file=sys.stderr, flush=True)
    before, t0 = os.getloadavg(), time.monotonic()
    try:
        proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout_s,
                              check=False)
    except subprocess.TimeoutExpired:
        print(f"figures: {row.name} ran past {timeout_s:.0f} s", file=sys.stderr)
        return None
    if proc.returncode != 0:
        print(f"figures: {row.name} failed ({proc.returncode}):\n{proc.stderr[-2000:]}",
              file=sys.stderr)
        return None
    result = json.loads(proc.stdout)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"command": ["mario", *argv, "--json"], "wall_s":
                                round(time.monotonic() - t0, 1), "load_before": before,
                                "load_after": os.getloadavg(), "machine": machine(),
                                "result": result}, indent=1) + "\n")
    return result


def _options_changed(before: tuple[str, ...], after: tuple[str, ...]) -> str:
    """The ``--option value`` pairs of ``after`` that ``before`` lacks, as typed."""
    pairs = {(a, b) for a, b in zip(before, (*before[1:], ""), strict=True)}
    return " ".join(f"{a} {b}" for a, b in zip(after, (*after[1:], ""), strict=True)
                    if a.startswith("--") and not b.startswith("--") and (a, b) not in pairs)


#: when the camera drives' defaults last changed (docs/vo.md, *Keyframes*; docs/fusion.md,
#: *With the camera, since 24 Dec*): a camera cell measured before it says so
CAMERA_DEFAULTS_SINCE = "2026-12-24 02:00 UTC"


def _older_camera_defaults(row: Row) -> bool:
    """A drive with the camera on the default VO and fusion."""
    pinned = "vo.keyframe_max_frames=1" in row.argv  # the old settings, spelled out
    return "drive" in row.argv and "--camera" in row.argv and not pinned


#: when the twin's physics last changed (Euler integrator, wheel servo kv 3: docs/sim.md, *The
#: integrator and the wheels*; the turn noise set again, docs/fusion.md): every drive's
#: figures moved, so a drive cell measured before it says so
TWIN_PHYSICS_SINCE = "2026-12-24 22:13 UTC"


def _older_physics(row: Row) -> bool:
    """A drive on the twin."""
    return "drive" in row.argv


#: when the fusion's inputs last changed: the base's slip covariance on by default, the
#: camera-less files fusing the wheels' twist (docs/fusion.md, *The slip covariance by
#: default*); a fused figure measured before it, on a command that does not set the gain
#: itself, says so
WHEEL_COVARIANCE_SINCE = "2026-12-25 00:50 UTC"


def _older_wheel_covariance(row: Row) -> bool:
    """A fused figure of a drive whose command does not set the slip gain."""
    pinned = any("base.odom_var_slip_gain" in a for a in row.argv)
    return row.fused and not pinned


#: when the camera files' heading filter stopped giving VO's yaw rate a bias state
#: (docs/fusion.md, *VO's yaw rate has no bias*): a fused camera figure on the default
#: fusion measured before it says so
VO_RATE_BIAS_SINCE = "2026-12-25 03:35 UTC"


def _older_vo_rate_bias(row: Row) -> bool:
    """A fused figure of a camera drive on one of the svo_* files with the heading filter."""
    fusion = row.argv[row.argv.index("--fusion") + 1] if "--fusion" in row.argv else ""
    return (row.fused and "--camera" in row.argv
            and fusion in ("", "svo_wo_imu", "svo_wo_imu_gps", "svo_wo_imu_heading_bias"))


#: (since, which rows, what the cell says) for each change that moved saved figures, newest
#: last; a cell gets the first whose change came after it was measured. "YYYY-MM-DD HH:MM
#: UTC" sorts as text.
STALE_MARKERS: tuple[tuple[str, Callable[[Row], bool], str], ...] = (
    (CAMERA_DEFAULTS_SINCE, _older_camera_defaults, "before the 24 Dec camera defaults"),
    (TWIN_PHYSICS_SINCE, _older_physics, "before the twin's 24 Dec integrator change"),
    (WHEEL_COVARIANCE_SINCE, _older_wheel_covariance,
     "before the 25 Dec wheel covariance default"),
    (VO_RATE_BIAS_SINCE, _older_vo_rate_bias, "before the 25 Dec VO rate-bias change"),
)


def _stale(row: Row, date_utc: str) -> str | None:
    """What a cell measured at ``date_utc`` says it predates, or None when it is current."""
    for since, applies, text in STALE_MARKERS:
        if date_utc < since and applies(row):
            return text
    return None


def _cell(row: Row, out: Path) -> tuple[str, dict[str, Any] | None]:
    """A row's figure from its saved run, or what to run to measure it."""
    path = out / "runs" / f"{row.stem}.json"
    if not path.exists():  # said, not dropped: the table shows what it lacks
        return f"not measured in this run (`scripts/figures.py --row {row.stem}`)", None
    saved = json.loads(path.read_text())
    value = row.read(saved["result"])
    date = saved["machine"]["date_utc"]
    stale = _stale(row, date)
    if stale is not None:
        value += f" ({date[:16]} UTC, {stale})"
    return value, {"command": saved["command"], "figure": row.figure, "value": value,
                   "wall_s": saved["wall_s"], "load_before": saved["load_before"],
                   "date_utc": saved["machine"]["date_utc"],
                   "cpu_model": saved["machine"].get("cpu_model", "not recorded")}


def table(out: Path, quick: bool, sections: list[str]) -> tuple[str, dict[str, Any]]:
    """The markdown tables and the JSON of every figure, from the saved runs.

    A section whose rows have ``--conditions field`` variants gets an ``ideal`` and a
    ``field`` column (the field command is the ideal one with the preset added, unless
    its cell says otherwise); the others one ``MARIO`` column.
    """
    lines, figures = [], {}
    for key in sections:
        title, rows = SECTIONS[key]
        two = not quick and any(r.field_row() for r in rows)
        lines += [f"**{title}**", "",
                  "| command | figure | ideal | field (`--conditions field`) | thesis / floor |"
                  if two else "| command | figure | MARIO | thesis / floor |",
                  "| --- | --- | --- | --- | --- |" if two else "| --- | --- | --- | --- |"]
        for row in rows:
            argv = row.quick if quick else row.argv
            if argv is None:
                continue
            shown = " ".join(a for a in argv if a != "--no-report")
            value, fig = _cell(row, out)
            if fig:
                figures[row.name] = fig
            cells = [f"`mario {shown}`", row.figure, value]
            if two:
                frow = row.field_row()
                fvalue, ffig = _cell(frow, out) if frow else ("–", None)
                if frow and frow.argv != with_field(row.argv):  # say how it differs
                    fvalue += f" (`{_options_changed(with_field(row.argv), frow.argv)}`)"
                if frow and ffig:
                    figures[frow.name] = ffig
                cells.append(fvalue)
            lines.append(f"| {' | '.join([*cells, row.thesis])} |")
        lines.append("")
    return "\n".join(lines), figures


def main(argv: list[str] | None = None) -> int:
    """Run the sections asked for, then write OUT/figures.md and OUT/figures.json."""
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--only", action="append", choices=sorted(SECTIONS), default=None,
                        help="run only this section (repeatable); the table keeps the others' "
                             "saved runs")
    parser.add_argument("--quick", action="store_true",
                        help="short stand-ins for every command (checks the script, not the "
                             "figures); writes to out/figures-quick, never the README")
    parser.add_argument("--row", action="append", default=None, metavar="NAME",
                        help="run only the row of this name (repeatable)")
    parser.add_argument("--force", action="store_true", help="rerun commands already saved")
    parser.add_argument("--ideal-only", action="store_true",
                        help="leave out the --conditions field variants of the drives")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "figures")
    parser.add_argument("--timeout", type=float, default=4 * 3600, help="per command, s")
    parser.add_argument("--write-readme", action="store_true",
                        help="replace README.md's block between the figures markers")
    args = parser.parse_args(argv)
    out = (ROOT / "out" / "figures-quick") if args.quick else args.out  # quick: not committed
    run_sections = args.only or list(SECTIONS)
    start = machine()
    failed = []
    for key in run_sections:
        rows = [r for row in SECTIONS[key][1]
                for r in (row, None if args.quick else row.field_row()) if r is not None]
        if args.ideal_only:
            rows = [r for r in rows if r.argv is None or "field" not in r.argv]
        for row in rows:
            if args.row and row.name not in args.row:
                continue
            if run_row(row, out, args.quick, args.force, args.timeout) is None and (
                    (row.quick if args.quick else row.argv) is not None):
                failed.append(row.name)
    text, figures = table(out, args.quick, list(SECTIONS))
    m = machine()
    head = (f"Measured by `uv run python scripts/figures.py` on {m['host']} ({m['cpus']} CPUs, "
            f"{m['cpu_model']}, "
            f"{m['platform']}), table written {m['date_utc']}; each row's date, CPU, wall time "
            "and load are in docs/figures/figures.json (rows come from different days and "
            "CPUs, so compare a timing with those of its own date; timings under load are "
            "pessimistic; accuracy figures depend on neither). Median [min, max] where a "
            "figure spreads.\n\n")
    out.mkdir(parents=True, exist_ok=True)
    (out / "figures.md").write_text(head + text)
    (out / "figures.json").write_text(json.dumps({"started": start, "finished": m,
                                                  "quick": args.quick, "figures": figures},
                                                 indent=1) + "\n")
    print(f"figures: wrote {out / 'figures.md'} and figures.json", file=sys.stderr)
    if args.write_readme and not args.quick:
        readme = ROOT / "README.md"
        body = readme.read_text()
        if BEGIN not in body or END not in body:
            print(f"figures: README.md has no {BEGIN} ... {END} block", file=sys.stderr)
            return 2
        pre, rest = body.split(BEGIN, 1)
        post = rest.split(END, 1)[1]
        readme.write_text(f"{pre}{BEGIN}\n{head}{text}{END}{post}")
    if failed:
        print(f"figures: failed or skipped: {', '.join(failed)}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
