"""`mario vo-eval` on a KITTI-layout folder written from the synthetic corridor, and a smoke run
of `mario bench vo` (figures are the benchmark's business; here only the JSON shape)."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from mario_tools.cli import main
from mario_vo.camera import StereoCamera
from mario_vo.synthetic import render_sequence

CAM = StereoCamera.zed_vga()


def _write_kitti(root: Path, n: int) -> list[np.ndarray]:
    (root / "image_0").mkdir(parents=True)
    (root / "image_1").mkdir()
    seq = render_sequence(CAM, n, step_m=(0.0, 0.0, 0.3), rotvec_rad=(0.0, 0.01, 0.0), seed=2)
    poses = []
    for k, (left, right, pose) in enumerate(seq):
        cv2.imwrite(str(root / "image_0" / f"{k:06d}.png"), left)
        cv2.imwrite(str(root / "image_1" / f"{k:06d}.png"), right)
        poses.append(" ".join(f"{v:.9e}" for v in pose[:3].reshape(-1)))
    f, cu, cv, b = CAM.f_px, CAM.cu_px, CAM.cv_px, CAM.baseline_m
    p0 = [f, 0, cu, 0, 0, f, cv, 0, 0, 0, 1, 0]
    p1 = [f, 0, cu, -f * b, 0, f, cv, 0, 0, 0, 1, 0]
    (root / "calib.txt").write_text("P0: " + " ".join(map(str, p0)) + "\nP1: "
                                    + " ".join(map(str, p1)) + "\n")
    (root / "poses.txt").write_text("\n".join(poses) + "\n")
    return [p for *_, p in seq]


@pytest.mark.slow
def test_vo_eval_scores_a_synthetic_sequence(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    _write_kitti(tmp_path / "seq", 10)
    plot = tmp_path / "traj.png"
    assert main(["vo-eval", str(tmp_path / "seq"), "--json", "--plot", str(plot)]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["frames"] == 10 and result["failed_frames"] == 0
    assert result["path_length_m"] == pytest.approx(2.7, abs=0.01)   # 9 steps of 0.3 m
    # measured 0.2-0.5 %; per-frame errors of ~2 mm on 0.3 m steps allow ~1 %
    assert result["kitti"]["t_err_pct"] < 2.0
    assert len(result["kitti"]["lengths_m"]) == 2       # a quarter and a half of the path
    assert result["ate_rmse_aligned_m"] < 0.02
    assert result["ms_median"] > 0.0
    assert plot.stat().st_size > 1000


def test_vo_eval_reports_a_bad_folder(tmp_path: Path) -> None:
    assert main(["vo-eval", str(tmp_path)]) == 1


@pytest.mark.slow
def test_vo_eval_seeds_report_the_spread_and_set_reaches_vo(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _write_kitti(tmp_path / "seq", 6)
    assert main(["vo-eval", str(tmp_path / "seq"), "--json", "--seeds", "3"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["runs"] == 3 and summary["seeds"] == [0, 1, 2]
    assert [r["seed"] for r in summary["each"]] == [0, 1, 2]
    ate = summary["ate_rmse_aligned_m"]
    each = [r["ate_rmse_aligned_m"] for r in summary["each"]]
    assert ate["min"] == min(each) and ate["max"] == max(each)
    assert ate["min"] <= ate["median"] <= ate["max"]
    # an override reaches VO: no frame can have 10 000 matches, so every increment fails
    assert main(["vo-eval", str(tmp_path / "seq"), "--json", "--set", "min_matches=10000"]) == 0
    assert json.loads(capsys.readouterr().out)["failed_frames"] == 5


@pytest.mark.parametrize("args", [
    ["--set", "inlier_threshold_px=0"],       # VoParams refuses it
    ["--set", "no_such_parameter=1"],         # unknown name
    ["--set", "max_features"],                # not NAME=VALUE
    ["--set", "max_features=lots"],           # not a number
    ["--seeds", "2", "--set", "seed=4"],      # --seeds sets the seed itself
    ["--seeds", "0"],
])
def test_vo_eval_refuses_bad_settings_before_running(
        tmp_path: Path, args: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    _write_kitti(tmp_path / "seq", 2)
    assert main(["vo-eval", str(tmp_path / "seq"), *args]) == 2
    err = capsys.readouterr().err
    assert err.strip().startswith("vo-eval:") and "Traceback" not in err


def test_parse_settings_reads_yaml_scalars() -> None:
    from mario_tools.vo_eval import parse_settings

    assert parse_settings(["max_features=3", "half_resolution=false",
                           "inlier_threshold_px=1.5"]) == {
        "max_features": 3, "half_resolution": False, "inlier_threshold_px": 1.5}
    assert isinstance(parse_settings(["max_features=3"])["max_features"], int)
    assert parse_settings(["final_huber_px=5e-1"]) == {"final_huber_px": 0.5}  # as ROS 2 reads it


@pytest.mark.slow
def test_bench_vo_json_shape(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "vo", "--source", "synthetic", "-n", "3", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    for size in ("vga", "hd720"):
        for key in ("median_ms", "p95_ms", "fps", "peak_mb"):
            assert result[size][key] > 0.0
        assert "synthetic" in result[size]["source"]
