"""Tests of forcepos.loop: one loop description, every view derived from it, parts added once.

The oracles are independent: closed-loop and sample-to-sample matrices written here from SPEC's
equations, scipy's expm, eigenvalues against the exact polynomials, and the exact simulation's
own sample map against the analysed one.
"""

import numpy as np
import pytest
from reference import A_cl
from scipy.linalg import expm

import forcepos
from forcepos import parts
from forcepos.loop import Loop
from forcepos.study import paper

T = paper.T


def report_loop(ctl, k_E, k_f, T=None):
    """The report's loop written out by hand: state [x_r, v_r, x_e, v_e, q], homogeneous part.

    u = k5 q - k_1..4 x (eq. 9), q' = x_i - x_e with x_i = -k_f k_E x_e (x_d = f_d = x_E = 0).
    Continuous time: the closed-loop matrix; sampled (forward rectangle, SPEC): the sample map.
    """
    p = ctl.plant
    K, k5 = ctl.gains[:-1], ctl.gains[-1]
    A, B = p.A(k_E), p.B
    if T is None:
        M = np.zeros((5, 5))
        M[:4, :4] = A - B @ K[None, :]
        M[:4, 4] = B[:, 0] * k5
        M[4, 2] = -(1.0 + k_f * k_E)
        return M
    F = np.zeros((5, 5))
    F[:4, :4], F[:4, 4:] = A, B
    E = expm(F * T)
    Phi, Gamma = E[:4, :4], E[:4, 4:]
    M = np.zeros((5, 5))
    M[:4, :4] = Phi - Gamma @ K[None, :]
    M[:4, 4] = Gamma[:, 0] * k5
    M[4, 2] = -T * (1.0 + k_f * k_E)
    M[4, 4] = 1.0
    return M


def lagged_loop(ctl, k_E, k_f, tau, T=None):
    """The report's loop with a first-order actuator lag u_a' = (u - u_a)/tau, by hand.

    State [x_r, v_r, x_e, v_e, u_a, q]; the plant is driven by u_a. Sampled: the lag is hardware
    behind the hold, so it moves with the plant over the sample.
    """
    p = ctl.plant
    K, k5 = ctl.gains[:-1], ctl.gains[-1]
    A, B = p.A(k_E), p.B[:, 0]
    if T is None:
        M = np.zeros((6, 6))
        M[:4, :4] = A
        M[:4, 4] = B
        M[4, :4] = -K / tau
        M[4, 4] = -1.0 / tau
        M[4, 5] = k5 / tau
        M[5, 2] = -(1.0 + k_f * k_E)
        return M
    F = np.zeros((6, 6))  # [x, u_a, u held]
    F[:4, :4], F[:4, 4], F[4, 4], F[4, 5] = A, B, -1.0 / tau, 1.0 / tau
    E = expm(F * T)
    M = np.zeros((6, 6))  # [x, u_a, q]; the held u = k5 q - K x, set at the sample
    M[:5, :5] = E[:5, :5] - np.outer(E[:5, 5], np.r_[K, 0.0])
    M[:5, 5] = E[:5, 5] * k5
    M[5, 2] = -T * (1.0 + k_f * k_E)
    M[5, 5] = 1.0
    return M


def lag(tau=5e-3):
    return parts.first_order_lag(tau, "u", "u_a", name="actuator", physical=True)


@pytest.fixture(scope="module")
def ctl():
    return paper.controller(1)


# ----------------------------------------------------------------------------- structure
def test_the_report_loop_has_the_papers_states_and_matrices(ctl):
    loop = Loop(ctl, k_E=1e5, k_f=0.02)
    assert loop.state_names() == ("x_r", "v_r", "x_e", "v_e", "q")
    np.testing.assert_allclose(
        loop.closed_loop_matrix(), report_loop(ctl, 1e5, 0.02), rtol=1e-15, atol=1e-12
    )
    sampled = Loop(ctl, k_E=1e5, k_f=0.02, T=T)
    assert sampled.held_signals == ("u",)
    assert sampled.hybrid().names == ("x_r", "v_r", "x_e", "v_e", "q", "u", "one")
    np.testing.assert_allclose(
        sampled.sample_matrix(), report_loop(ctl, 1e5, 0.02, T), rtol=1e-13, atol=1e-13
    )


def test_the_report_form_of_the_closed_loop_matrix_is_the_loops(ctl):
    # eq. (11): A_z - B_z k^T in the report's z5 = integral of x_e is the loop's matrix with q = -z5
    S = np.diag([1.0, 1.0, 1.0, 1.0, -1.0])
    for k_E in (0.0, 1e5):
        np.testing.assert_array_equal(
            A_cl(ctl, k_E), S @ Loop(ctl, k_E=k_E).closed_loop_matrix() @ S
        )


def test_the_polynomials_are_the_matrices_eigenvalues(ctl):
    # two derivations from one description: the exact polynomials (plant's physical form,
    # Faddeev-LeVerrier, Cramer) and the interconnected state matrix
    filtered = parts.first_order_lag(0.002, "f_e", "f_m", name="force filter")
    for loop in (
        Loop(ctl, k_E=1e5, k_f=0.02),
        Loop(ctl, k_E=1e4, k_f=0.01, k_i=0.05),
        Loop(ctl, k_E=1e5, k_f=0.02).with_part(lag(), on="u"),
        Loop(ctl, k_E=1e3, k_f=0.004, k_i=0.1)
        .with_part(filtered, on="f_e")
        .with_part(lag(), on="u"),
    ):
        poly = loop.polynomials()
        roots = np.sort_complex(
            np.roots(
                poly.P + loop.k_f * loop.k_E * np.r_[np.zeros(len(poly.P) - len(poly.N)), poly.N]
            )
        )
        eig = np.sort_complex(np.linalg.eigvals(loop.closed_loop_matrix()))
        assert len(roots) == len(loop.state_names())
        np.testing.assert_allclose(roots, eig, rtol=1e-8, atol=1e-9)
        np.testing.assert_allclose(np.sort_complex(loop.poles()), eig, rtol=1e-8, atol=1e-9)


def test_go_from_the_polynomials_is_the_state_space_transfer_function(ctl):
    loop = Loop(ctl, k_E=1e5).with_part(lag(), on="u")
    poly = loop.polynomials()
    A = loop.closed_loop_matrix()
    names = loop.state_names()
    b = np.zeros(len(names))
    b[names.index("q")] = 1.0  # x_i enters through q' = x_i - x_e
    c = np.zeros(len(names))
    c[names.index("x_e")] = 1.0
    for s in (0.3j, 2 + 5j, 226j):
        go = c @ np.linalg.solve(s * np.eye(len(A)) - A, b)
        assert np.polyval(poly.go_num, s) / np.polyval(poly.P_position, s) == pytest.approx(
            go, rel=1e-9
        )
    assert np.polyval(poly.go_num, 0.0) / np.polyval(poly.P_position, 0.0) == pytest.approx(1.0)


# ----------------------------------------------------------------------------- adding parts
def test_a_part_that_changes_nothing_changes_nothing(ctl):
    # a force filter whose pole went to infinity is a pass-through; H = k_f + 0/s adds no state
    sc = paper.FIG8
    setting = {k: sc[k] for k in ("k_E", "k_f", "x_E", "x_d", "f_d")}
    base = Loop(ctl, **setting, T=T)
    same = (
        Loop(ctl, **setting, T=T, k_i=0.0)
        .with_part(parts.pass_through("f_e", "f_m", name="force filter"), on="f_e")
        .with_part(parts.pass_through("u", "u_out", name="driver"), on="u")
    )
    assert same.state_names() == base.state_names()
    for b, s in ((base, same), (replace_T(base, None), replace_T(same, None))):
        np.testing.assert_array_equal(b.poles(), s.poles())
        assert b.gain_bound() == s.gain_bound()
    assert base.verdict().message == same.verdict().message
    run_b = base.simulate(t_end=sc.t_end)
    run_s = same.simulate(t_end=sc.t_end)
    np.testing.assert_array_equal(run_b.x, run_s.x)
    np.testing.assert_array_equal(run_b.u, run_s.u)
    np.testing.assert_array_equal(run_b.contact_times, run_s.contact_times)
    # and the public Fig. 8 run is this loop's
    np.testing.assert_array_equal(forcepos.simulate(ctl, **sc).x, run_b.x)


def replace_T(loop, T):
    from dataclasses import replace

    return replace(loop, T=T)


@pytest.mark.parametrize("contact", [False, True])
def test_an_actuator_lag_changes_the_loop_and_the_simulated_map_is_the_analysed_one(ctl, contact):
    tau, k_E, k_f = 5e-3, 1e5, 0.02
    # In contact the barrier sits 10 m below a state balanced on it (the sensor pressing the end
    # effector into the barrier, the command holding the robot): unit perturbations stay in contact
    # for the whole sample. In free motion the barrier is 10 m away.
    x_E = -10.0 if contact else 10.0
    loop = Loop(ctl, k_E=k_E, k_f=k_f, x_E=x_E, T=T).with_part(lag(tau), on="u")
    names = loop.state_names()
    assert names == ("x_r", "v_r", "x_e", "v_e", "u_a", "q")
    M = loop.sample_matrix(contact=contact)
    np.testing.assert_allclose(
        M,
        lagged_loop(ctl, k_E if contact else 0.0, k_f if contact else 0.0, tau, T),
        rtol=1e-12,
        atol=1e-12 * np.abs(M).max(),
    )
    # the exact simulation's own map over one sample, column by column
    p = ctl.plant
    base = np.zeros(len(names))
    if contact:
        pen = 10.0  # x_e - x_E
        base[2] = x_E + pen
        base[0] = base[2] + k_E * pen / p.k_s  # the sensor presses: k_s (x_r - x_e) = k_E pen
        base[4] = p.k_s * (base[0] - base[2])  # the force that holds the robot
        base[5] = (base[4] + ctl.gains[:-1] @ base[:4]) / ctl.gains[-1]  # u = k5 q - K x
    cols = []

    def one_sample(z):
        run = loop.simulate(t_end=T, x0=z[:4], initial={"u_a": z[4], "q": z[5]})
        assert len(run.contact_times) == 0 and run.state_names[:6] == names
        return run.states[-1, :6]

    z_base = one_sample(base)
    for i in range(len(names)):
        cols.append(one_sample(base + np.eye(len(names))[i]) - z_base)
    simulated = np.array(cols).T
    np.testing.assert_allclose(simulated, M, rtol=1e-12, atol=1e-12 * np.abs(M).max())


def test_an_actuator_lag_lowers_the_bound_and_vanishes_as_it_gets_fast(ctl):
    base = Loop(ctl, k_E=1e5).gain_bound().g_max  # 2041.34, the table's
    slow = Loop(ctl, k_E=1e5).with_part(lag(5e-3), on="u").gain_bound().g_max
    fast = Loop(ctl, k_E=1e5).with_part(lag(1e-7), on="u").gain_bound().g_max
    assert base == pytest.approx(2041.338, rel=1e-6)
    assert slow < base
    assert fast == pytest.approx(base, rel=1e-4)
    # the continuous bound is exact: the lagged loop's matrix is stable just below, not above
    loop = Loop(ctl, k_E=1e5).with_part(lag(5e-3), on="u")
    for g, stable in ((slow * (1 - 1e-9), True), (slow * (1 + 1e-9), False)):
        A = lagged_loop(ctl, 1e5, g / 1e5, 5e-3)
        assert (np.max(np.linalg.eigvals(A).real) < 0) == stable
        assert loop.with_gain(g / 1e5).verdict().stable == stable


@pytest.mark.parametrize("delay", [0, 1, 2])
def test_the_exact_sampled_bound_of_new_parts_is_the_spectral_radius_crossing(ctl, delay):
    loop = Loop(ctl, k_E=1e5, T=T, delay=delay).with_part(lag(2e-3), on="u")
    b = loop.gain_bound()
    assert b.method.startswith("exact") and 0 < b.g_max < 2041.34
    # to the resolution test_analysis asks of the report's loop (the polynomial route's accuracy)
    for g, stable in ((b.g_max * (1 - 1e-7), True), (b.g_max * (1 + 1e-7), False)):
        rho = np.max(np.abs(np.linalg.eigvals(loop.with_gain(g / 1e5).sample_matrix())))
        assert (rho < 1.0) == stable


def test_a_one_sample_delay_holds_the_command_computed_a_sample_earlier(ctl):
    k_E, k_f = 1e5, 0.02
    loop = Loop(ctl, k_E=k_E, k_f=k_f, T=T, delay=1)
    assert loop.state_names() == ("x_r", "v_r", "x_e", "v_e", "q", "u_delayed1")
    # by hand: [x, q, pending]: x+ = Phi x + Gamma pending; q+ = q - T (1 + g) x_e;
    # pending+ = k5 q - K x
    p = ctl.plant
    F = np.zeros((5, 5))
    F[:4, :4], F[:4, 4:] = p.A(k_E), p.B
    E = expm(F * T)
    M = np.zeros((6, 6))
    M[:4, :4], M[:4, 5] = E[:4, :4], E[:4, 4]
    M[4, 2], M[4, 4] = -T * (1 + k_f * k_E), 1.0
    M[5, :4], M[5, 4] = -ctl.gains[:-1], ctl.gains[-1]
    np.testing.assert_allclose(loop.sample_matrix(), M, rtol=1e-13, atol=1e-13)
    # the run: the command applied over [t_k, t_k+1) is the one computed at t_k-1
    run = Loop(ctl, k_E=k_E, k_f=k_f, x_E=0.2, x_d=0.202, T=T, delay=1).simulate(t_end=0.5)
    now = run.states[:, run.state_names.index("q")] * ctl.gains[-1] - run.x @ ctl.gains[:-1]
    np.testing.assert_allclose(run.u[1:], now[:-1], rtol=1e-12, atol=1e-9)
    assert run.u[0] == 0.0


def test_a_nine_root_locus_is_smooth(ctl):
    # lag + integral force action + a force filter + an actuator driver lag: 9 states
    loop = (
        Loop(ctl, k_E=1e4, k_i=0.02)
        .with_part(parts.first_order_lag(1e-3, "f_e", "f_m", name="filter"), on="f_e")
        .with_part(lag(2e-3), on="u")
        .with_part(
            parts.first_order_lag(1e-3, "u_a", "u_b", name="driver", physical=True), on="u_a"
        )
    )
    assert len(loop.state_names()) == 9
    rl = loop.root_locus()
    assert rl.roots.shape[1] == 9
    moved = np.abs(np.diff(rl.roots, axis=0))
    assert np.all(
        moved <= 0.05 * np.maximum(np.abs(rl.roots[:-1]), 1e-9 * np.abs(rl.roots).max()) + 1e-12
    )
    for i in (0, len(rl.gains) // 2, -1):
        eig = np.linalg.eigvals(loop.with_gain(rl.gains[i] / 1e4).closed_loop_matrix())
        np.testing.assert_allclose(
            np.sort_complex(rl.roots[i]), np.sort_complex(eig), rtol=1e-7, atol=1e-8
        )


def test_bad_parts_are_refused(ctl):
    loop = Loop(ctl, k_E=1e5)
    with pytest.raises(ValueError, match="on must name a signal of the loop"):
        loop.with_part(lag(), on="nothing")
    with pytest.raises(ValueError, match="must read 'u' as its first input"):
        loop.with_part(parts.pass_through("x_e", "y"), on="u")
    with pytest.raises(ValueError, match="part must be a forcepos.parts.Part"):
        loop.with_part("lag", on="u")
    with pytest.raises(ValueError, match="delay = 1 samples applies to a sampled controller only"):
        Loop(ctl, k_E=1e5, delay=1)
    with pytest.raises(ValueError, match="delay must be >= 0 samples"):
        Loop(ctl, k_E=1e5, T=T, delay=-1)
    with pytest.raises(ValueError, match="tau must be > 0 s"):
        parts.first_order_lag(0.0, "u", "u_a")
    with pytest.raises(ValueError, match="initial: 'w' is not a state of the loop"):
        Loop(ctl, k_E=1e5, T=T).simulate(t_end=T, initial={"w": 1.0})


def test_the_public_functions_take_the_loops_options(ctl):
    # one list of options (LOOP_OPTIONS), accepted by every analysis function and by simulate
    with_lag = Loop(ctl, k_E=1e5, k_f=0.02, T=T, actuator_lag=5e-3)
    by_part = Loop(ctl, k_E=1e5, k_f=0.02, T=T).with_part(lag(5e-3), on="u")
    np.testing.assert_array_equal(with_lag.sample_matrix(), by_part.sample_matrix())
    assert forcepos.max_force_gain(ctl, 1e5, T=T, actuator_lag=5e-3) == by_part.gain_bound().g_max
    np.testing.assert_array_equal(
        forcepos.force_loop_poles(ctl, 1e5, 0.02, T=T, delay=1),
        Loop(ctl, k_E=1e5, k_f=0.02, T=T, delay=1).poles(),
    )
    assert (
        forcepos.stability(ctl, 1e5, 0.02, k_i=0.01).message
        == Loop(ctl, k_E=1e5, k_f=0.02, k_i=0.01).verdict().message
    )
    run = forcepos.simulate(ctl, **paper.FIG9, actuator_lag=5e-3)
    assert run.state_names[:5] == ("x_r", "v_r", "x_e", "v_e", "u_a")
    with pytest.raises(ValueError, match="unknown loop option 'sensors'; the options are"):
        forcepos.max_force_gain(ctl, 1e5, sensors="wrist")
    with pytest.raises(ValueError, match="actuator_lag must be >= 0 s"):
        forcepos.simulate(ctl, **paper.FIG9, actuator_lag=-1.0)


@pytest.mark.parametrize(
    "implementation",
    [
        {"T": 0.01},
        {"T": None},
        {"T": 0.01, "integrator": "analog"},
        {"T": 0.01, "actuator_lag": 5e-3},
        {"T": 0.01, "delay": 2, "k_i": 0.01},
        {"T": 0.01, "f_res": 2.0, "sensor": "wrist"},
    ],
)
def test_hybrid_maps_are_each_loops_own_to_the_last_bit(ctl, implementation):
    # Loops that differ in k_E, k_f, x_E, x_d, f_d, their maps computed together: each the
    # numbers of its own Loop.hybrid(), bit for bit. Zero gain and stiffness (another wiring),
    # a far barrier (positions from x_d), set points below and above f_res, negative forces.
    rng = np.random.default_rng(7)
    N = 12
    k_E = np.exp(rng.uniform(np.log(1e3), np.log(1e8), N))
    k_E[0] = 0.0
    k_f = np.exp(rng.uniform(np.log(1e-6), np.log(1.0), N))
    k_f[1] = 0.0
    x_E = rng.uniform(-0.5, 0.5, N)
    x_E[2] = 1e3
    x_d = x_E + rng.uniform(-5e-3, 5e-3, N)
    f_d = rng.uniform(-5.0, 5.0, N)
    template = Loop(ctl, k_E=1e5, k_f=0.02, x_E=0.2, x_d=0.202, **implementation)
    flows, jumps, u_rows = template.hybrid_maps(k_E=k_E, k_f=k_f, x_E=x_E, x_d=x_d, f_d=f_d)
    for i in range(N):
        own = Loop(
            ctl, k_E=k_E[i], k_f=k_f[i], x_E=x_E[i], x_d=x_d[i], f_d=f_d[i], **implementation
        ).hybrid()
        np.testing.assert_array_equal(flows[i], np.stack(own.flow))
        np.testing.assert_array_equal(jumps[i], np.stack(own.jump))
        np.testing.assert_array_equal(u_rows[i], np.stack(own.signals["u"]))
    assert len({f.tobytes() + j.tobytes() for f, j in zip(flows, jumps)}) == N  # all differ


def test_position_origins_follow_the_rule_of_each_loop(ctl):
    x_E = np.array([0.2, 1e3, -0.2, 0.0])
    x_d = np.array([0.202, 0.1, 0.2, 0.0])
    loops = [Loop(ctl, k_E=1e5, x_E=a, x_d=b, T=T) for a, b in zip(x_E, x_d)]
    np.testing.assert_array_equal(
        forcepos.hybrid.position_origins(x_E, x_d), [lp.position_origin() for lp in loops]
    )
    assert forcepos.hybrid.position_origins(x_E, x_d).tolist() == [0.2, 0.1, 0.2, 0.0]


def test_flow_map_is_kept_by_the_exact_matrix_and_returns_copies():
    G = np.zeros((5, 5))
    G[:4, :4] = paper.PLANT.A(1e5)
    G[:4, 4] = paper.PLANT.B[:, 0]
    E = forcepos.linalg.flow_map(G, 0.01)
    np.testing.assert_allclose(E, expm(G * 0.01), rtol=1e-12, atol=1e-15)
    first = E.copy()
    E[0, 0] = 123.0  # the caller's copy: the kept one is untouched
    again = forcepos.linalg.flow_map(G.copy(), 0.01)
    np.testing.assert_array_equal(again, first)
    G[0, 1] = np.nextafter(G[0, 1], 2.0)  # one ulp: another matrix, another map
    assert not np.array_equal(forcepos.linalg.flow_map(G, 0.01), again)
