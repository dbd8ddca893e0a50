"""The base's CLI pieces: `mario plot singularity` and `mario bench base` (figures, not timings).

They live in mario_tools/ but belong to this package's work, so their tests sit here.
"""

from __future__ import annotations

import argparse
import json
import math

from mario_tools.bench import base as bench_base
from mario_tools.plots import singularity as plot_singularity

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_plot_singularity_writes_pngs_and_reports_the_border_error(tmp_path, capsys):
    parser = argparse.ArgumentParser()
    plot_singularity.add_arguments(parser)
    args = parser.parse_args(["--out", str(tmp_path / "figs"), "--json", "--grid", "21"])
    assert plot_singularity.run(args) == 0
    result = json.loads(capsys.readouterr().out)
    assert len(result["files"]) == 3
    for name in result["files"]:
        with open(name, "rb") as fh:
            assert fh.read(8) == PNG_MAGIC
    q = result["q_m"]
    # Fig 5.7: the ICR sits on wheel 2; avoidance puts it on the border and drives wheel 2
    fig = result["fig_5_7"]
    assert abs(fig["wheel_rates_without_rad_s"][1]) < 0.02
    assert abs(fig["wheel_rates_with_rad_s"][1]) > 0.3
    assert fig["corrected_border_error_m"] < 0.2 * q
    assert math.isclose(fig["icr_m"][0], 0.188, abs_tol=1e-3)
    # the fuzzy estimate is approximate (thesis: "not directed exactly on the border")
    assert 0.0 < result["border_error_mean_over_q"] < 0.2
    assert result["border_error_worst_over_q"] < 2 / 3  # 2 output terms (test_singularity)
    assert result["grid"]["rho_deg"][0] == 5.0
    assert result["fig_5_6_max_step_m"] < 2 * q


def test_bench_base_reports_every_figure():
    result = bench_base.measure(calls=20, batch=50, repeats=1)
    for key in ("ik_fk_us", "ik_avoid_us", "ik_avoid_batch_us", "control_step_us"):
        assert result[key] > 0.0 and math.isfinite(result[key])
    assert isinstance(result["floors_met"], bool)
