"""Demanded steering rate along an ICR path: the singularity shows as an unbounded rate."""

from __future__ import annotations

import numpy as np
import pytest

from mario_tools.singularity_figures import demanded_steer_rate_rad_s, singularity_figures


def test_an_icr_far_away_demands_almost_no_steering():
    t = np.linspace(0, 1, 51)
    icr = np.column_stack([t, np.full_like(t, 5.0), 10.0 + t * 0.1])
    assert demanded_steer_rate_rad_s(icr).max() < 0.01


def test_an_icr_crossing_a_wheel_axis_demands_a_huge_rate():
    # ICR moves at 0.3 m/s along y passing 5 mm beside wheel 2's axis at (0.188, 0.188):
    # ψ_2 turns by ~π within a few mm, dψ/dt peaks at v / d = 0.3 / 0.005 = 60 rad/s
    t = np.linspace(0, 1, 1001)
    icr = np.column_stack([t, np.full_like(t, 0.188 + 0.005), 0.188 + 0.3 * (t - 0.5)])
    rate = demanded_steer_rate_rad_s(icr).max()
    assert rate == pytest.approx(60.0, rel=0.05)


def test_an_icr_on_the_disc_edge_demands_a_rate_bounded_by_speed_over_radius():
    # an ICR circling wheel 2 on its 0.08 m disc edge at 0.2 m/s: dψ/dt = v / q = 2.5 rad/s
    t = np.linspace(0, 1, 201)
    a = 0.2 / 0.08 * t
    icr = np.column_stack([t, 0.188 + 0.08 * np.cos(a), 0.188 + 0.08 * np.sin(a)])
    assert demanded_steer_rate_rad_s(icr).max() == pytest.approx(2.5, rel=0.01)


def test_figures_report_the_border_error_of_corrected_icrs():
    t = np.linspace(0, 1, 11)
    raw = np.column_stack([t, np.full_like(t, 0.188), np.full_like(t, 0.188)])  # on W2
    q = 0.08
    cor = np.column_stack([t, np.full_like(t, 0.188 + 0.9 * q), np.full_like(t, 0.188)])
    jc = np.column_stack([t, np.zeros((11, 4)), np.full((11, 4), 2.0)])
    fig = singularity_figures(jc, raw, cor, 0.0, 1.0)
    assert fig["icr_border_error_max_m"] == pytest.approx(0.1 * q)
    assert fig["min_wheel_speed_rad_s"] == pytest.approx(2.0)
