"""Fuzzy ICR singularity avoidance: Fig 5.7, symmetry, continuity, no NaN, exact reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mario_base.errors import ParamsError
from mario_base.kinematics import icr_from_twist, inverse_kinematics, wheel_velocities
from mario_base.params import BaseParams
from mario_base.singularity import (
    avoid_singularity,
    border_error_m,
    correct_icr,
    deltas_at,
    disc_inputs,
    edge_weight,
    fade_at_edge,
    fuzzy_deltas,
    geometric_deltas,
    no_memory,
)

P = BaseParams()
W = P.wheel_xy_m
Q = P.singular_radius_m
FIG_5_7 = np.array([0.1, -0.1, 0.53])


def test_disc_inputs_geometry():
    """ρ = 0 between the centre and W on W's ray, π beyond W, π/2 across it (eq 5.4)."""
    w2 = W[1]
    u = w2 / np.linalg.norm(w2)
    perp = np.array([-u[1], u[0]])
    icr = np.array([w2 - 0.03 * u, w2 + 0.03 * u, w2 + 0.03 * perp, w2])
    r, rho = disc_inputs(icr, W)
    np.testing.assert_allclose(r[:, 1], [0.03, 0.03, 0.03, 0.0], atol=1e-12)
    np.testing.assert_allclose(rho[:3, 1], [0.0, math.pi, math.pi / 2], atol=1e-7)
    assert np.isfinite(rho).all()


def test_geometric_deltas_on_the_axis_ray():
    """On W's own ray the disc edges are at ‖W‖ ∓ q: δ1 = q − r, δ2 = q + r for ρ = 0."""
    w2 = W[1]
    u = w2 / np.linalg.norm(w2)
    icr = (w2 - 0.03 * u)[None, :]
    d1, d2, ok = geometric_deltas(icr, w2, Q)
    assert ok[0]
    assert math.isclose(d1[0], Q - 0.03, abs_tol=1e-12)
    assert math.isclose(d2[0], Q + 0.03, abs_tol=1e-12)


def test_fig_5_7_without_avoidance_wheel_2_stops_and_the_others_orbit_it():
    params = BaseParams(singularity_avoidance=False)
    ik = inverse_kinematics(FIG_5_7, params, np.zeros(4))
    rate = ik.wheel_rate_rad_s[0]
    assert abs(rate[1]) * params.wheel_radius_m < 1e-3      # wheel 2 (index 1) ~ 0 m/s
    icr = np.array([0.188, 0.188])
    for i in (0, 2, 3):  # the others: speed θ̇·‖W_i − W2‖, direction perpendicular to it
        dist = np.linalg.norm(W[i] - icr)
        assert math.isclose(abs(rate[i]) * 0.0825, 0.53 * dist, rel_tol=1e-2)
        v = wheel_velocities(FIG_5_7, W)[0, i]
        assert abs(v @ (W[i] - icr)) < 2e-3


def test_fig_5_7_with_avoidance_wheel_2_moves_and_icr_is_on_the_border():
    tw, icr, res = avoid_singularity(FIG_5_7, P, no_memory())
    assert res.wheel[0] == 1
    assert border_error_m(res.icr_corrected_m, W[1], Q)[0] < 0.2 * Q
    # λ kept: the corrected ICR lies on the raw ICR's ray from the centre
    a, b = res.icr_corrected_m[0], icr[0]
    cross = a[0] * b[1] - a[1] * b[0]
    assert abs(cross) < 1e-12 and res.icr_corrected_m[0] @ icr[0] > 0
    assert tw[0, 2] == 0.53                               # θ̇ kept
    ik = inverse_kinematics(tw, P, np.zeros(4))
    speed2 = abs(ik.wheel_rate_rad_s[0, 1]) * P.wheel_radius_m
    assert speed2 > 0.5 * 0.53 * Q                         # ≈ θ̇ q with the ICR on the border


@given(st.floats(0.0, 1.0), st.floats(0.0, math.pi))
@settings(deadline=None)  # a shared, loaded machine: no per-example deadline
def test_delta1_delta2_symmetry(r_n, rho):
    """δ2(r, ρ) = δ1(r, π − ρ) and the exact solution has the same symmetry (far from W)."""
    d1, d2 = fuzzy_deltas(np.array([r_n * Q]), np.array([rho]), Q)
    e1, e2 = fuzzy_deltas(np.array([r_n * Q]), np.array([math.pi - rho]), Q)
    assert math.isclose(d2[0], e1[0], abs_tol=1e-12)
    assert math.isclose(d1[0], e2[0], abs_tol=1e-12)
    assert 0.0 <= d1[0] <= 2 * Q and 0.0 <= d2[0] <= 2 * Q


def test_geometric_symmetry_for_a_far_disc():
    """For ‖W‖ ≫ q the rays are parallel and δ1(ρ) = δ2(π − ρ) holds exactly in the limit."""
    far = np.array([100.0, 0.0])
    rho = np.linspace(0.1, math.pi - 0.1, 9)
    _, a1, a2 = deltas_at(np.full(9, 0.6), rho, far, Q)
    _, b1, b2 = deltas_at(np.full(9, 0.6), math.pi - rho, far, Q)
    np.testing.assert_allclose(a1, b2, atol=1e-4)
    np.testing.assert_allclose(a2, b1, atol=1e-4)


def test_fuzzy_follows_the_exact_solution_on_average():
    r_n, rho = np.meshgrid(np.linspace(0.0, 1.0, 11), np.linspace(0.05, math.pi, 20))
    _, g1, _ = deltas_at(r_n.ravel(), rho.ravel(), W[1], Q)
    f1, _ = fuzzy_deltas(r_n.ravel() * Q, rho.ravel(), Q)
    assert np.mean(np.abs(f1 - g1)) < 0.25 * Q


def _path_across_disc(offset_m: float, n: int = 400) -> np.ndarray:
    """ICRs on a straight line crossing wheel 2's disc, ``offset_m`` beside its centre."""
    w2 = W[1]
    u = w2 / np.linalg.norm(w2)
    perp = np.array([-u[1], u[0]])
    s = np.linspace(-2.5 * Q, 2.5 * Q, n)
    return w2 + offset_m * u + s[:, None] * perp


def _run_path(icrs: np.ndarray, method: str = "fuzzy", fraction: float = 0.0) -> np.ndarray:
    """Corrected ICRs along a path, with eq 5.6's memory; ``fraction`` > 0 fades the
    correction in at the disc edge as the base does (singular_blend_fraction)."""
    side = no_memory(1)
    out = []
    for icr in icrs:
        res = correct_icr(icr[None, :], W, Q, side, method)
        side = res.side
        if fraction > 0:
            res = fade_at_edge(icr[None, :], res, W, Q, fraction)
        out.append(res.icr_corrected_m[0])
    return np.array(out)


def _step_bound_m(step_m: float, fraction: float) -> float:
    """Largest move of the corrected ICR for a raw-ICR step ``step_m`` if the correction is
    continuous: the step itself, the fade's weight changing by at most 1.5/(f·q) per metre
    (smoothstep) times the largest correction 2q, and the correction itself changing by at
    most its range 2q across one disc radius q."""
    return step_m * (1.0 + 1.5 / (fraction * Q) * 2 * Q + 2.0)


def test_corrected_path_is_continuous_and_keeps_one_side():
    f = P.singular_blend_fraction
    for offset in (-0.06, -0.03, 0.0, 0.03, 0.06):
        icrs = _path_across_disc(offset)
        step = float(np.linalg.norm(icrs[1] - icrs[0]))
        out = _run_path(icrs, fraction=f)
        jumps = np.linalg.norm(np.diff(out, axis=0), axis=1)
        assert jumps.max() <= _step_bound_m(step, f), offset   # 8 steps = 0.1 q here
        r, _ = disc_inputs(out, W)
        core = np.linalg.norm(icrs - W[1], axis=1) < (1 - f) * Q
        if not core.any():  # a path that only grazes the outer ring
            continue
        # inside the fade's inner edge the thesis's correction is whole: near the border
        # and on one side of W
        radial = np.linalg.norm(out[core], axis=1) - np.linalg.norm(W[1])
        assert np.all(np.sign(radial) == np.sign(radial[0]))
        assert np.max(np.abs(r[core, 1] - Q)) < 0.35 * Q


def test_the_unfaded_correction_jumps_at_the_disc_edge():
    """Why the base fades: Table 5.2 alone moves an ICR just inside the edge by up to
    0.75 q, so the raw corrected path jumps where the ICR enters the disc."""
    icrs = _path_across_disc(0.0)
    step = float(np.linalg.norm(icrs[1] - icrs[0]))
    jumps = np.linalg.norm(np.diff(_run_path(icrs), axis=0), axis=1)
    assert jumps.max() > _step_bound_m(step, 0.6)
    assert jumps.max() > 0.5 * Q


def test_edge_weight_is_a_smoothstep_from_the_edge_to_the_inner_fraction():
    f = 0.6
    r = np.array([Q, 1.2 * Q, (1 - f) * Q, 0.0, (1 - f / 2) * Q])
    np.testing.assert_allclose(edge_weight(r, Q, f), [0.0, 0.0, 1.0, 1.0, 0.5], atol=1e-12)
    grid = np.linspace(0.0, Q, 201)
    w = edge_weight(grid, Q, f)
    assert np.all(np.diff(w) <= 1e-15)                         # falls monotonically to the edge
    slope = np.abs(np.diff(w) / np.diff(grid))
    assert slope.max() <= 1.5 / (f * Q) * (1 + 1e-3)           # smoothstep's steepest slope
    assert slope[-1] < 0.05 * slope.max()                      # flat where it meets the edge
    ring = grid > (1 - f) * Q
    assert slope[ring[1:]][0] < 0.05 * slope.max()            # and where it meets the core


def test_singular_blend_fraction_fades_only_the_outer_ring():
    """avoid_singularity with the fade: the raw correction from r ≤ (1 − f) q inwards (the
    Fig 5.7 case included), the raw ICR at the edge, a blend between; 0 turns it off."""
    f = 0.6
    faded = BaseParams(singular_blend_fraction=f)
    raw = BaseParams(singular_blend_fraction=0.0)
    u = W[1] / np.linalg.norm(W[1])
    for r_q, expected_w in ((0.2, 1.0), (0.4, 1.0), (0.7, None), (0.999, 0.0)):
        icr = W[1] - r_q * Q * u
        tw = np.array([icr[1] * 0.5, -icr[0] * 0.5, 0.5])       # ICR at icr, θ̇ = 0.5
        _, icr_raw, res_f = avoid_singularity(tw, faded, no_memory())
        _, _, res_r = avoid_singularity(tw, raw, no_memory())
        w = edge_weight(np.array([r_q * Q]), Q, f)[0]
        if expected_w is not None:
            assert w == pytest.approx(expected_w, abs=1e-3)
        np.testing.assert_allclose(res_f.icr_corrected_m[0],
                                   icr_raw[0] + w * (res_r.icr_corrected_m[0] - icr_raw[0]),
                                   atol=1e-12)
        if expected_w is None:  # the blend really is between the two
            assert 0.05 < w < 0.95
            assert not np.allclose(res_f.icr_corrected_m[0], res_r.icr_corrected_m[0])
    _, _, at_axis = avoid_singularity(FIG_5_7, faded, no_memory())
    _, _, at_axis_raw = avoid_singularity(FIG_5_7, raw, no_memory())
    np.testing.assert_allclose(at_axis.icr_corrected_m, at_axis_raw.icr_corrected_m)
    with pytest.raises(ParamsError, match="singular_blend_fraction"):
        BaseParams(singular_blend_fraction=1.5)


def test_fuzzy_border_error_within_the_output_terms_resolution():
    """Table 5.2's seven output terms span δ ∈ [0, 2q]: s = q/3 apart. A centroid between
    two adjacent terms is within s of the exact move where the rule is within one term of
    the geometry (45 of 49 cells): mean error under s/3, the entry side (the smaller move,
    eq 5.6) within 1.25 s, either side within 2 s. A table read with ρ mirrored, or an
    output scaled wrong, breaks these (the old check, worst <= 2 q, could not fail)."""
    from mario_tools.plots.singularity import border_errors

    s = Q / 3
    fig = border_errors(P, math.radians(5.0), 41)
    assert fig["border_error_mean_m"] < s / 3
    assert fig["entry_side_border_error_worst_over_q"] * Q < 1.25 * s
    assert fig["border_error_worst_m"] < 2 * s


def test_geometric_method_puts_the_icr_exactly_on_the_border():
    icrs = _path_across_disc(0.02)
    out = _run_path(icrs, "geometric")
    inside = np.linalg.norm(icrs - W[1], axis=1) < Q
    np.testing.assert_allclose(border_error_m(out[inside], W[1], Q), 0.0, atol=1e-12)
    # continuity: the path enters on the near edge and stays there, so no jump until it exits
    jumps = np.linalg.norm(np.diff(out, axis=0), axis=1)
    assert jumps.max() < 2 * Q


def test_memory_keeps_the_side_across_the_midline():
    """Eq 5.6: entering near the inner edge moves inwards, and stays inwards past the middle."""
    w2 = W[1]
    u = w2 / np.linalg.norm(w2)
    first = correct_icr((w2 - 0.9 * Q * u)[None, :], W, Q, no_memory(1))
    assert first.side[0, 1] == -1
    beyond = correct_icr((w2 + 0.5 * Q * u)[None, :], W, Q, first.side)
    assert beyond.side[0, 1] == -1
    assert np.linalg.norm(beyond.icr_corrected_m[0]) < np.linalg.norm(w2)
    fresh = correct_icr((w2 + 0.5 * Q * u)[None, :], W, Q, no_memory(1))
    assert fresh.side[0, 1] == 1


def test_outside_every_disc_nothing_changes_and_memory_clears():
    icr = np.array([[1.0, 2.0]])
    res = correct_icr(icr, W, Q, np.array([[0, -1, 0, 0]], dtype=np.int8))
    np.testing.assert_array_equal(res.icr_corrected_m, icr)
    assert res.wheel[0] == -1 and not res.side.any()


def test_no_nan_over_a_dense_grid_and_edge_cases():
    vx, vy, w = np.meshgrid(np.linspace(-1.3, 1.3, 27), np.linspace(-1.3, 1.3, 27),
                            np.concatenate([np.linspace(-3, 3, 25), [1e-12, -1e-12, 1e-300]]))
    tw = np.column_stack([vx.ravel(), vy.ravel(), w.ravel()])
    on_axes = np.array([[W[i, 1] * w_, -W[i, 0] * w_, w_] for i in range(4)
                        for w_ in (0.53, -0.53, 2.0)])  # ICR exactly on each axis
    huge = np.array([[1e9, 0.0, 1e-9], [0.0, 0.0, 0.0], [1e-300, 1e-300, 1e-300]])
    tw = np.vstack([tw, on_axes, huge])
    out, icr, res = avoid_singularity(tw, P, no_memory(len(tw)))
    for arr in (out, icr, res.icr_corrected_m, res.delta1_m, res.delta2_m):
        assert np.all(np.isfinite(arr))
    ik = inverse_kinematics(out, P, np.zeros(4))
    assert np.all(np.isfinite(ik.steer_rad)) and np.all(np.isfinite(ik.wheel_rate_rad_s))
    hit = res.wheel >= 0
    assert hit[len(tw) - 15:len(tw) - 3].all()          # every on-axis ICR was moved
    assert np.all(border_error_m(res.icr_corrected_m[len(tw) - 15:len(tw) - 3],
                                 W[res.wheel[len(tw) - 15:len(tw) - 3]], Q) < 0.2 * Q)


def test_avoidance_only_in_coordinated_mode():
    tw = np.array([[0.3, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    out, _, res = avoid_singularity(tw, P, no_memory(3))
    np.testing.assert_array_equal(out, tw)
    assert np.all(res.wheel == -1)


def test_batch_equals_single():
    rng = np.random.default_rng(5)
    icr = W[1] + rng.uniform(-Q, Q, (40, 2))
    batch = correct_icr(icr, W, Q, no_memory(40))
    for k in range(40):
        one = correct_icr(icr[k:k + 1], W, Q, no_memory(1))
        np.testing.assert_allclose(one.icr_corrected_m[0], batch.icr_corrected_m[k])


def test_icr_on_axis_for_negative_rate():
    """The sign of θ̇ matters: ICR on wheel 4 at (−0.188, −0.188) with θ̇ < 0."""
    w = -0.8
    tw = np.array([W[3, 1] * w, -W[3, 0] * w, w])
    np.testing.assert_allclose(icr_from_twist(tw, 1e-4)[0], W[3])
    _, _, res = avoid_singularity(tw, P, no_memory())
    assert res.wheel[0] == 3


def test_rule_table_follows_the_geometry_of_rho():
    """Table 5.2 fits δ1 = √(q² − r² sin²ρ) − r cos ρ (far disc) with ρ = ∠(W − ICR, W).

    This pins down the meaning of ρ: read the other way round (ρ ↦ π − ρ) the table would
    disagree with the geometry by several output terms.
    """
    from mario_base.singularity import INPUT_TERMS, OUTPUT_TERMS, RULE_TABLE

    value = {name: k / (len(OUTPUT_TERMS) - 1) for k, name in enumerate(OUTPUT_TERMS)}
    table = np.array([[value[c] for c in row] for row in RULE_TABLE])
    r, rho = np.meshgrid(np.arange(7) / 6, np.arange(7) / 6 * math.pi, indexing="ij")

    def geometry(rho_):
        return (np.sqrt(np.maximum(1 - r**2 * np.sin(rho_) ** 2, 0)) - r * np.cos(rho_)) / 2

    fit = np.abs(table - geometry(rho))
    flipped = np.abs(table - geometry(math.pi - rho))
    assert len(INPUT_TERMS) == 7
    assert np.mean(fit) < 0.06
    assert np.count_nonzero(fit <= 0.125 + 1e-9) >= 45
    assert np.mean(flipped) > 3 * np.mean(fit)
