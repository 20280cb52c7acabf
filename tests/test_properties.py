"""Property tests over random physical plants and random stable pole sets (hypothesis)."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from reference import A_cl
from scipy.optimize import linear_sum_assignment

import forcepos
from forcepos import Plant, design_position_controller

log_uniform = lambda lo, hi: st.floats(math.log(lo), math.log(hi)).map(math.exp)  # noqa: E731

plants = st.builds(
    Plant,
    m_r=log_uniform(1.0, 100.0),
    m_e=log_uniform(0.1, 10.0),
    c_r=st.floats(0.0, 1000.0),
    c_s=st.floats(0.0, 50.0),
    k_s=log_uniform(100.0, 1e5),
)


@st.composite
def pole_sets(draw):
    """Five stable poles: real ones and complex pairs (damping 0.1..1), 0.5 to 100 rad/s."""
    pairs = draw(st.integers(0, 2))
    poles = [-draw(log_uniform(0.5, 100.0)) for _ in range(5 - 2 * pairs)]
    for _ in range(pairs):
        w, zeta = draw(log_uniform(0.5, 100.0)), draw(st.floats(0.1, 0.999))
        poles += [
            complex(-zeta * w, w * math.sqrt(1 - zeta**2)),
            complex(-zeta * w, -w * math.sqrt(1 - zeta**2)),
        ]
    return poles


def design_or_refusal(plant, poles):
    """The design, or None when it is refused as too ill-conditioned to verify (the only refusal)."""
    try:
        return design_position_controller(plant, poles)
    except ValueError as err:
        assert "too ill-conditioned to verify" in str(err), str(err)
        return None


# derandomized: CI runs the same examples every time (a failure is reproducible, not a flake);
# cases a random run once found are kept below as explicit examples
SETTINGS = settings(
    max_examples=150,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)


def clusters(poles, rtol=0.1):
    """Groups of poles chained within 10 % of each other (written out here, not imported)."""
    groups = []
    for i, p in enumerate(poles):
        near = [
            g
            for g in groups
            if any(abs(p - poles[j]) <= rtol * max(abs(p), abs(poles[j])) for j in g)
        ]
        merged = [i] + [j for g in near for j in g]
        groups = [g for g in groups if g not in near] + [merged]
    return groups


@SETTINGS
@given(plants, pole_sets())
# a five-fold pole of a light end effector on a stiff sensor: the cluster's mean was right but a
# member landed 11 % off; now refused as too ill-conditioned to verify
@example(Plant(m_r=1.0, m_e=math.exp(-2.0), c_r=0.0, c_s=0.0, k_s=math.exp(10.0)), [-1.0] * 5)
def test_placed_poles_match(plant, poles):
    ctl = design_or_refusal(plant, poles)
    if ctl is None:
        return
    eig = np.linalg.eigvals(A_cl(ctl, 0.0))
    poles = np.asarray(poles, complex)
    rows, cols = linear_sum_assignment(np.abs(poles[:, None] - eig[None, :]))
    poles, eig = poles[rows], eig[cols]
    scale = np.abs(poles)  # relative to each pole, never absolute
    assert ctl.placement_error == pytest.approx(
        np.max(np.abs(eig - poles) / scale), rel=1e-6, abs=1e-15
    )
    for g in clusters(list(poles)):
        if len(g) == 1:
            # An isolated pole: to the 1e-3 the design guarantees (it refuses worse).
            assert abs(eig[g[0]] - poles[g[0]]) <= 1e-3 * scale[g[0]]
        else:
            # Close or repeated poles: individually ill-conditioned (a 5-fold pole moves by a few
            # per cent under rounding), but the cluster's mean is well conditioned.
            assert np.all(np.abs(eig[g] - poles[g]) <= 0.1 * scale[g])
            mean = poles[g].mean()
            assert abs(eig[g].mean() - mean) <= 1e-3 * abs(mean)


@SETTINGS
@given(plants, pole_sets())
def test_gp_dc_gain_is_one(plant, poles):
    ctl = design_or_refusal(plant, poles)
    if ctl is None:
        return
    tf = forcepos.Gp(ctl)
    assert tf.num[0][0][-1] == tf.den[0][0][-1]
    assert tf.dcgain() == pytest.approx(1.0, abs=3e-16)
    for k_E in (1e3, 1e5):
        assert forcepos.Go(ctl, k_E).num[0][0][-1] == forcepos.Go(ctl, k_E).den[0][0][-1]


def force_loop_matrix(ctl, k_E, g):
    p = ctl.plant
    M = np.zeros((5, 5))
    M[:4, :4] = p.A(k_E) - p.B @ ctl.gains[None, :4]
    M[:4, 4] = p.B[:, 0] * ctl.gains[4]
    M[4, 2] = -(1.0 + g)
    return M


@SETTINGS
@given(plants, pole_sets(), st.sampled_from([1e3, 1e4, 1e5]))
def test_bound_agrees_with_brute_force_eigenvalues(plant, poles, k_E):
    ctl = design_or_refusal(plant, poles)
    if ctl is None:
        return
    b = forcepos.force_gain_bound(ctl, k_E)
    growth = lambda g: np.max(np.linalg.eigvals(force_loop_matrix(ctl, k_E, g)).real)  # noqa: E731
    if not b.stable_at_zero:
        assert b.g_max == 0.0 and growth(0.0) > -1e-9
        return
    assert growth(0.0) < 0
    if math.isinf(b.g_max):
        assert growth(1e9) < 0
        return
    # Just below the bound stable, just above unstable (a margin of 1e-6 relative).
    assert growth(b.g_max * (1 - 1e-6)) < 0 < growth(b.g_max * (1 + 1e-6))
