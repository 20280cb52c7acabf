"""Tests of forcepos.observer and the loop's observer option: placement, separation, mismatch.

Oracles: the 9-state loop [x; q; x_hat] written here (observer x_hat' = A_m x_hat + B u +
L (C x - C x_hat), controller u = k5 q - K x_hat, q' = x_i - x_hat_e, x_i = -k_f f_e),
eigenvalues of the model matrices, and the full-state runs.
"""

import numpy as np
import pytest
from reference import plant_zoh

import forcepos
from forcepos import design_observer
from forcepos.loop import Loop
from forcepos.study import paper

T = paper.T
POLES = (-50.0, -60.0, -70.0, -80.0)
K_E = 1e5


def nine_state(ctl, k_E, k_f, obs, contact=True):
    """The continuous loop with a (fixed-model) observer, by hand; positions from the barrier."""
    p = ctl.plant
    K, k5 = ctl.gains[:-1], ctl.gains[-1]
    A, B = p.A(k_E if contact else 0.0), p.B[:, 0]
    Am, L, C = obs.A(contact), obs.gain(None, contact), obs.C
    M = np.zeros((9, 9))  # [x (4), q, x_hat (4)]
    M[:4, :4] = A
    M[:4, 4] = B * k5
    M[:4, 5:] = -np.outer(B, K)
    M[4, 2] = -k_f * (k_E if contact else 0.0)  # x_i = -k_f f_e
    M[4, 7] = -1.0  # q' = x_i - x_hat_e
    M[5:, 5:] = Am - L @ C - np.outer(B, K)
    M[5:, 4] = B * k5
    M[5:, :4] = L @ C
    return M


def union(*parts):
    return np.sort_complex(np.concatenate([np.asarray(p, complex) for p in parts]))


def distance(a, b):
    """Largest distance from a pole of ``a`` to the nearest of ``b``."""
    return max(np.min(np.abs(np.asarray(b) - p)) for p in np.asarray(a))


@pytest.fixture(scope="module", params=[1, 2], ids=["set1", "set2"])
def ctl(request):
    return paper.controller(request.param)


# ----------------------------------------------------------------------------- the design
@pytest.mark.parametrize("k_E", [0.0, K_E])
def test_the_observer_places_its_poles(k_E):
    obs = design_observer(paper.PLANT, POLES, k_E=k_E)
    np.testing.assert_allclose(
        np.sort(obs.error_poles().real), np.sort(POLES), rtol=1e-9
    )  # eig(A - L C)
    assert obs.L.shape == (4, 2)
    z = np.sort_complex(obs.error_poles(T))  # the exact sampled observer: exp(p T)
    np.testing.assert_allclose(z, np.sort_complex(np.exp(np.array(POLES) * T)), rtol=1e-8)
    Phi, _ = obs.zoh(T)
    np.testing.assert_allclose(obs.error_matrix(T), Phi - obs.gain(T) @ obs.C, rtol=0, atol=0)
    pair = design_observer(paper.PLANT, [-30 + 40j, -30 - 40j, -90, -90], k_E=k_E)
    np.testing.assert_allclose(
        np.sort_complex(pair.error_poles()),
        np.sort_complex([-30 - 40j, -30 + 40j, -90, -90]),
        rtol=1e-7,
    )


def test_the_forward_rectangle_observer_fails_where_omega_T_is_not_small():
    # the decision: a sampled loop runs the observer as the exact zero-order-hold observer.
    # Run as a forward-rectangle sum, the contact model's error map I + T (A - L C) leaves the
    # unit circle once an observer pole passes 2/T = 200 1/s
    fast = design_observer(paper.PLANT, [-150, -180, -210, -240], k_E=K_E, discretization="forward")
    assert np.max(np.abs(fast.error_poles(T))) > 1.0
    assert fast.with_poles(POLES).discretization == "forward"
    exact = design_observer(paper.PLANT, fast.poles, k_E=K_E)
    assert np.max(np.abs(exact.error_poles(T))) == pytest.approx(np.exp(-150 * T), rel=1e-9)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"poles": [-1, -2, -3]}, "poles must be 4 numbers"),
        ({"poles": [-1, -2, -3, 4]}, "poles must lie in the left half-plane"),
        ({"poles": [-1, -2, -3 + 1j, -3 + 2j]}, "real or complex-conjugate pairs"),
        ({"poles": [-5, -5, -5, -6]}, "observer poles: cannot place poles"),
        ({"k_E": -1.0}, "k_E must be >= 0 N/m"),
        ({"discretization": "tustin"}, "discretization must be one of 'exact', 'forward'"),
        ({"switching": "yes"}, "switching must be True or False"),
    ],
)
def test_bad_observer_arguments_are_refused(kwargs, message):
    args = {"poles": POLES, **kwargs}
    with pytest.raises(ValueError, match=message):
        design_observer(paper.PLANT, args.pop("poles"), **args)


# ----------------------------------------------------------------------------- separation
def test_with_a_matched_observer_the_loop_s_poles_are_the_controller_s_and_the_observer_s(ctl):
    obs = design_observer(paper.PLANT, POLES, k_E=K_E)
    for k_f in (0.002, 0.02):
        loop = Loop(ctl, k_E=K_E, k_f=k_f, observer=obs)
        got = np.sort_complex(loop.poles())
        by_hand = np.sort_complex(np.linalg.eigvals(nine_state(ctl, K_E, k_f, obs)))
        want = union(forcepos.force_loop_poles(ctl, K_E, k_f), POLES)
        scale = np.abs(want).max()
        np.testing.assert_allclose(got, by_hand, rtol=1e-8, atol=1e-9 * scale)
        np.testing.assert_allclose(got, want, rtol=1e-8, atol=1e-9 * scale)
        # sampled, exact observer: the sampled loop's poles and exp(p T); with a delay too
        for delay in (0, 1):
            sampled = Loop(ctl, k_E=K_E, k_f=k_f, observer=obs, T=T, delay=delay)
            z = sampled.poles()
            plain = forcepos.force_loop_poles(ctl, K_E, k_f, T=T, delay=delay)
            np.testing.assert_allclose(
                np.sort_complex(z), union(plain, np.exp(np.array(POLES) * T)), atol=1e-9
            )
        # an analog observer inside the sampled loop (analog integrator): likewise
        analog = Loop(ctl, k_E=K_E, k_f=k_f, observer=obs, T=T, integrator="analog")
        plain = forcepos.force_loop_poles(ctl, K_E, k_f, T=T, integrator="analog")
        np.testing.assert_allclose(
            np.sort_complex(analog.poles()),
            union(plain, np.exp(np.array(POLES) * T)),
            atol=1e-9,
        )
    # the bounds do not move
    assert forcepos.max_force_gain(ctl, K_E, observer=obs) == pytest.approx(
        forcepos.max_force_gain(ctl, K_E), rel=1e-9
    )
    assert forcepos.max_force_gain(ctl, K_E, T=T, observer=obs) == pytest.approx(
        forcepos.max_force_gain(ctl, K_E, T=T), rel=1e-9
    )


def test_with_a_mismatched_barrier_stiffness_they_are_not(ctl):
    # the model's k_E half the barrier's: the poles move off the union by tens of 1/s (the
    # amount notebook 06 reports), and the loop is no longer the controller's
    obs = design_observer(paper.PLANT, POLES, k_E=K_E / 2)
    loop = Loop(ctl, k_E=K_E, k_f=0.02, observer=obs)
    got = loop.poles()
    np.testing.assert_allclose(
        np.sort_complex(got),
        np.sort_complex(np.linalg.eigvals(nine_state(ctl, K_E, 0.02, obs))),
        rtol=1e-8,
        atol=1e-9 * np.abs(got).max(),
    )
    want = union(forcepos.force_loop_poles(ctl, K_E, 0.02), POLES)
    assert distance(got, want) > 5.0
    # the free-motion model in contact: unstable already at k_f = 0 for these observer poles
    free = design_observer(paper.PLANT, POLES, k_E=0.0)
    assert forcepos.max_force_gain(ctl, K_E, observer=free) == 0.0
    assert not forcepos.stability(ctl, K_E, 0.0, observer=free).stable
    # and the contact model in free motion: unstable (the barrier the model pushes against is
    # not there)
    fixed = design_observer(paper.PLANT, POLES, k_E=K_E)
    free_loop = Loop(ctl, k_E=K_E, observer=fixed).closed_loop_matrix(contact=False)
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(free_loop)),
        np.sort_complex(np.linalg.eigvals(nine_state(ctl, K_E, 0.0, fixed, contact=False))),
        rtol=1e-8,
        atol=1e-8,
    )
    assert np.max(np.linalg.eigvals(free_loop).real) > 0


def test_a_switching_observer_separates_in_both_modes(ctl):
    obs = design_observer(paper.PLANT, POLES, k_E=K_E, switching=True)
    loop = Loop(ctl, k_E=K_E, k_f=0.02, observer=obs)
    free = np.linalg.eigvals(loop.closed_loop_matrix(contact=False))
    np.testing.assert_allclose(np.sort_complex(free), union(ctl.poles, POLES), rtol=1e-7)
    contact = np.linalg.eigvals(loop.closed_loop_matrix(contact=True))
    want = union(forcepos.force_loop_poles(ctl, K_E, 0.02), POLES)
    np.testing.assert_allclose(np.sort_complex(contact), want, rtol=1e-8, atol=1e-6)
    z = np.linalg.eigvals(Loop(ctl, k_E=K_E, observer=obs, T=T).sample_matrix(contact=False))
    plain = np.linalg.eigvals(Loop(ctl, k_E=K_E, T=T).sample_matrix(contact=False))
    np.testing.assert_allclose(
        np.sort_complex(z), union(plain, np.exp(np.array(POLES) * T)), atol=1e-9
    )


# ----------------------------------------------------------------------------- runs
def test_a_matched_switching_observer_changes_nothing_in_continuous_time():
    sc = paper.FIG9
    obs = design_observer(paper.PLANT, POLES, k_E=sc.k_E, switching=True)
    setting = {**sc, "T": None}
    with_obs = forcepos.simulate(sc.controller(), **setting, observer=obs)
    full = forcepos.simulate(sc.controller(), **setting)
    np.testing.assert_allclose(with_obs.x, full.x, rtol=0, atol=1e-11)
    np.testing.assert_allclose(with_obs.contact_times, full.contact_times, rtol=0, atol=1e-10)
    names = with_obs.state_names
    hat = [names.index(n) for n in forcepos.parts.ESTIMATES]
    np.testing.assert_allclose(with_obs.states[:, hat], with_obs.x, rtol=0, atol=1e-11)


def test_the_sampled_observer_is_exact_until_the_first_contact():
    # started at the true state, the zero-order-hold observer predicts the free motion exactly;
    # a contact inside a sample is where its model (switched at the samples) is wrong
    sc = paper.FIG9
    obs = design_observer(paper.PLANT, POLES, k_E=sc.k_E, switching=True)
    with_obs = forcepos.simulate(sc.controller(), **sc, observer=obs)
    full = forcepos.simulate(sc.controller(), **sc)
    before = full.t < full.contact_times[0]
    np.testing.assert_allclose(with_obs.x[before], full.x[before], rtol=0, atol=1e-13)
    assert np.max(np.abs(with_obs.x_e - full.x_e)) > 1e-4


def test_bad_observer_option_is_refused():
    with pytest.raises(ValueError, match="observer must be None or a forcepos.Observer"):
        Loop(paper.controller(1), k_E=K_E, observer="luenberger")


# ----------------------------------------------------------------------------- the placement
def _scipy_yt(A, B, poles):
    """The reference: scipy's own Tits-Yang placement, one sweep."""
    import warnings

    from scipy.signal import place_poles

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # one sweep does not meet its rtol
        return place_poles(A, B, poles, method="YT", maxiter=1).gain_matrix


def _observer_cases():
    C = design_observer(paper.PLANT, POLES).C
    for k_E in (0.0, 1e3, 1e5, 1e7):
        for a in (5.0, 50.0, 300.0):
            for p in (
                -a * np.array([1.0, 1.2, 1.4, 1.6]),
                np.array([-a + 1j * a, -a - 1j * a, -2 * a, -3 * a]),
                np.array([-a + 1j * a, -a - 1j * a, -2 * a + 0.5j * a, -2 * a - 0.5j * a]),
                -a * np.array([1.0, 1.0, 2.0, 2.0]),
            ):
                yield paper.PLANT.A(k_E).T, C.T, p
                yield plant_zoh(paper.PLANT, k_E, T)[0].T, C.T, np.exp(p * T)


def test_place_yt_computes_scipy_s_tits_yang_sweep():
    # the observer's dual pairs (continuous and zero-order hold, k_E from free motion to 1e7
    # N/m, real, complex and repeated poles): scipy's gain to rounding
    worst = 0.0
    for A, B, p in _observer_cases():
        K, ref = forcepos.linalg.place_yt(A, B, p), _scipy_yt(A, B, p)
        worst = max(worst, np.abs(K - ref).max() / np.abs(ref).max())
    assert worst < 1e-10
    # random pairs with two inputs, n = 3..6, real poles and one complex pair: the same
    # sweep, to the conditioning of those random problems
    rng = np.random.default_rng(1)
    for k in range(60):
        n = int(rng.integers(3, 7))
        A, B = rng.normal(size=(n, n)), rng.normal(size=(n, 2))
        p = -rng.uniform(0.5, 5.0, size=n).astype(complex)
        if k % 2 and n >= 4:
            p[0] += 1j
            p[1] = np.conj(p[0])
        K, ref = forcepos.linalg.place_yt(A, B, p), _scipy_yt(A, B, p)
        assert np.abs(K - ref).max() <= 1e-7 * max(1.0, np.abs(ref).max())
        np.testing.assert_allclose(
            np.sort_complex(np.linalg.eigvals(A - B @ K)), np.sort_complex(p), atol=1e-7
        )


@pytest.mark.parametrize(
    "A, B, poles, message",
    [
        (np.eye(4), np.ones((4, 3)), [-1, -2, -3, -4], r"shape \(n, 2\)"),
        (np.eye(4), np.ones((4, 2)), [-1, -2, -3, -4], "rank 2"),
        (np.eye(4), np.eye(4)[:, :2], [-1, -1, -1, -4], "repeated more than"),
        (np.eye(4), np.eye(4)[:, :2], [-1, -2, -3], "4 numbers"),
        (np.eye(4), np.eye(4)[:, :2], [-1 + 1j, -2, -3, -4], "conjugate pairs"),
    ],
)
def test_place_yt_refuses_what_it_cannot_place(A, B, poles, message):
    with pytest.raises(ValueError, match=message):
        forcepos.linalg.place_yt(A, B, poles)
