"""GPS figures of a drive: quality from NavSatFix, outages, the error where each alley is left."""

from __future__ import annotations

import numpy as np
import pytest

from mario_tools.gps_metrics import fix_quality, gps_figures, row_end_times
from mario_tools.metrics import Trajectory


def _traj(t: np.ndarray, x: np.ndarray, y: np.ndarray) -> Trajectory:
    q = np.tile([0.0, 0.0, 0.0, 1.0], (len(t), 1))
    return Trajectory(t, np.stack([x, y, np.zeros_like(x)], axis=1), q)


def test_quality_from_status_and_covariance() -> None:
    status = np.array([-1, 0, 1, 2, 2])
    var = np.array([0.0, 4.0, 1.0, 0.5, 0.015 ** 2])
    assert fix_quality(status, var).tolist() == [0, 1, 1, 2, 3]


def test_loop_figures() -> None:
    """A 20 m loop (out along y = 0, back along y = 3) at 0.5 m/s; fixes at 5 Hz, RTK only
    beyond the rows' ends; the fused estimate drifts 1 cm per metre inside the rows."""
    t = np.arange(0.0, 100.0, 0.02)
    s = 0.5 * t
    x = np.where(s < 20, s, np.where(s < 25, 20 + 1.5 * np.sin((s - 20) / 5 * np.pi),
                                     np.maximum(20 - (s - 25), -1.0)))
    y = np.where(s < 20, 0.0, np.where(s < 25, 1.5 - 1.5 * np.cos((s - 20) / 5 * np.pi), 3.0))
    gt = _traj(t, x, y)
    inside = (x > 0) & (x < 20)
    drift = np.where(inside, 0.01 * np.minimum(x, 20 - x), 0.0)
    fused = _traj(t, x + drift, y)
    ft = t[::10]
    fx = np.interp(ft, t, x)
    status = np.where((fx > 0) & (fx < 20), -1, 2)
    fixes = np.stack([ft, status, np.full(len(ft), 0.015 ** 2)], axis=1)
    ends = row_end_times(gt, 20.0)
    assert len(ends) == 2
    assert ends[0] == pytest.approx(40.0, abs=0.1)  # x = 20 reached at s = 20 m
    out = gps_figures(fixes, gt, fused, 0.0, 99.9, row_length_m=20.0)
    assert out["gps"]["rtk_fraction"] == pytest.approx(out["gps"]["fix_fraction"])
    assert 0.0 < out["gps"]["fix_fraction"] < 0.3
    assert out["outages"]["longest_s"] == pytest.approx(40.0, abs=0.5)
    assert out["outages"]["worst_error_m"] == pytest.approx(0.1, abs=0.01)  # mid-row
    assert len(out["row_ends"]["per_row_end"]) == 2
    assert out["row_ends"]["max_error_m"] < 0.01  # the drift model is 0 at the ends


def test_the_headland_rtk_figure_is_the_error_the_next_alley_starts_with() -> None:
    """Leaving the alley 0.4 m off; RTK once the robot is 0.5 m out on the headland takes
    the estimate back to 2 cm: the row end says 0.4 m, the headland's RTK 0.02 m."""
    t = np.arange(0.0, 60.0, 0.02)
    s = 0.5 * t
    x = np.where(s < 20, s, np.where(s < 25, 20 + 1.5 * np.sin((s - 20) / 5 * np.pi),
                                     20 - (s - 25)))
    y = np.where(s < 20, 0.0, np.where(s < 25, 1.5 - 1.5 * np.cos((s - 20) / 5 * np.pi), 3.0))
    gt = _traj(t, x, y)
    fused = _traj(t, x, y + np.where(t < 43.0, 0.4, 0.02))
    ft = t[::10]
    status = np.where(np.interp(ft, t, x) > 20.5, 2, -1)
    fixes = np.stack([ft, status, np.full(len(ft), 0.015 ** 2)], axis=1)
    out = gps_figures(fixes, gt, fused, 0.0, 59.9, row_length_m=20.0)
    (end,) = out["row_ends"]["per_row_end"]
    assert end["error_m"] == pytest.approx(0.4, abs=1e-6)
    assert end["rtk_after_s"] == pytest.approx(1.2, abs=0.21)  # x > 20.5 from t = 41.1 s
    assert end["rtk_error_m"] == pytest.approx(0.02, abs=1e-6)
    assert out["row_ends"]["max_rtk_error_m"] == pytest.approx(0.02, abs=1e-6)
    no_rtk = gps_figures(np.stack([ft, np.full(len(ft), -1.0), np.zeros(len(ft))], axis=1),
                         gt, fused, 0.0, 59.9, row_length_m=20.0)
    assert no_rtk["row_ends"]["per_row_end"][0]["rtk_error_m"] is None
    assert no_rtk["row_ends"]["max_rtk_error_m"] is None
