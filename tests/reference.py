"""Independent reference simulators for the tests: scipy's solve_ivp with event location, and
(``reference_extended``) the exact piecewise solution in 80-bit extended precision.

Contacts shorter than 1e-10 s would be missed (see the restart below); the simulations compared
have none.

Written from SPEC's sampled-data semantics, sharing nothing with forcepos.simulation but the
plant matrices of forcepos.plant: for each sample the controller computes u[k] and q[k+1] from
the state at t_k; the plant is integrated over the sample by DOP853 and restarted at every
crossing of x_e = x_E in the other mode (direction-specific events, so a restart exactly on the
surface does not find the crossing it starts from).
"""

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import expm
from scipy.linalg.lapack import dgebal


def _direction(A, w, x, thresholds=(1e-12, 1e-8, 1e-5, 1e-2, 1e1)):
    """Sign (+1, -1, or 0 at rest) of the first clearly nonzero time derivative of x_e at x."""
    d = A @ x + w
    for tol in thresholds:
        if abs(d[2]) > tol:
            return np.sign(d[2])
        d = A @ d
    return 0.0


def reference(
    ctl,
    *,
    k_E,
    k_f,
    x_E,
    x_d,
    f_d,
    T,
    t_end,
    x0=None,
    rtol=1e-12,
    atol=1e-14,
    integrator="forward",
    q0=0.0,
):
    """Returns (t, x_e at the samples, contact times, contact kinds); ``q0`` the integral at
    t = 0 (m s).

    ``integrator="forward"``: SPEC's forward-rectangle sum of the samples; ``"analog"``: the
    integral of ``x_i - x_e`` integrated with the plant inside the sample."""
    p = ctl.plant
    A = (p.A(0.0), p.A(k_E))
    B, D = p.B[:, 0], p.D[:, 0]
    K4, k5 = ctl.gains[:4], ctl.gains[4]
    n = int(round(t_end / T))
    x = np.zeros(4) if x0 is None else np.asarray(x0, float).copy()
    q = float(q0)
    s = 1 if x[2] >= x_E else 0
    xs, events = [x[2]], []
    for k in range(n):
        t0 = k * T
        f_e = k_E * (x[2] - x_E) if x[2] >= x_E else 0.0
        x_i = x_d + k_f * (f_d - f_e)
        u = k5 * q - K4 @ x
        if integrator == "forward":
            q = q + T * (x_i - x[2])
        state = np.append(x, q)
        t = t0
        while True:

            def rhs(_t, y, s=s, u=u):
                dx = A[s] @ y[:4] + B * u + s * D * k_E * x_E
                fe = s * k_E * (y[2] - x_E)
                dq = (x_d + k_f * (f_d - fe) - y[2]) if integrator == "analog" else 0.0
                return np.append(dx, dq)

            def hit(_t, y):
                return y[2] - x_E

            hit.terminal = True
            hit.direction = -1 if s == 1 else 1
            sol = solve_ivp(
                rhs, (t, t0 + T), state, method="DOP853", rtol=rtol, atol=atol, events=hit
            )
            if sol.status == 1 and sol.t_events[0][0] <= t + 1e-12:
                # On the surface at the start: which way does the motion go? The sign of the
                # first derivative of x_e - x_E that is clearly nonzero (the thresholds sit far
                # above the rounding noise of the absolute coordinates and far below the
                # derivatives a pushing or pulling controller produces).
                going = _direction(A[s], B * u + s * D * k_E * x_E, state[:4])
                if (s == 1 and going < 0) or (s == 0 and going > 0):
                    s = 1 - s
                    events.append((t, "make" if s else "break"))
                    continue
                # resting on the surface (h = 0 throughout): no crossing to find here
                sol = solve_ivp(rhs, (t, t0 + T), state, method="DOP853", rtol=rtol, atol=atol)
            if sol.status == 1:  # crossing
                t = float(sol.t_events[0][0])
                state = sol.y_events[0][0].copy()
                state[2] = x_E
                s = 1 - s
                events.append((t, "make" if s else "break"))
                if t >= t0 + T - 1e-15:
                    break
                # Leave the surface by a short event-free step, so that the next crossing is
                # bracketed away from this one (scipy's event search starts from a sign change):
                # contacts shorter than this would be missed.
                t_leave = min(t + 1e-10, t0 + T)
                sol = solve_ivp(
                    lambda _t, y, s=s: rhs(_t, y, s),
                    (t, t_leave),
                    state,
                    method="DOP853",
                    rtol=rtol,
                    atol=atol,
                )
                t, state = t_leave, sol.y[:, -1]
                if t >= t0 + T:
                    break
                continue
            state = sol.y[:, -1]
            break
        x = state[:4]
        if integrator == "analog":
            q = state[4]
        xs.append(x[2])
    return (
        np.arange(n + 1) * T,
        np.array(xs),
        np.array([e[0] for e in events]),
        [e[1] for e in events],
    )


def reference_continuous(
    ctl, *, k_E, k_f, x_E, x_d, f_d, t_end, output_step, x0=None, rtol=1e-12, atol=1e-14
):
    """The continuous-time controller (T=None): one ODE for plant and integrator, restarted at
    every crossing; returns (t, x_e at the output instants, contact times, contact kinds)."""
    p = ctl.plant
    A = (p.A(0.0), p.A(k_E))
    B, D = p.B[:, 0], p.D[:, 0]
    K4, k5 = ctl.gains[:4], ctl.gains[4]
    x = np.zeros(4) if x0 is None else np.asarray(x0, float).copy()
    y = np.append(x, 0.0)
    s = 1 if x[2] >= x_E else 0
    n = int(round(t_end / output_step))
    grid = np.arange(n + 1) * output_step
    xs, events = [y[2]], []
    t = 0.0
    for t_next in grid[1:]:
        while True:

            def rhs(_t, y, s=s):
                u = k5 * y[4] - K4 @ y[:4]
                fe = s * k_E * (y[2] - x_E)
                return np.append(
                    A[s] @ y[:4] + B * u + s * D * k_E * x_E, x_d + k_f * (f_d - fe) - y[2]
                )

            def hit(_t, y):
                return y[2] - x_E

            hit.terminal = True
            hit.direction = -1 if s == 1 else 1
            sol = solve_ivp(rhs, (t, t_next), y, method="DOP853", rtol=rtol, atol=atol, events=hit)
            if sol.status == 1 and sol.t_events[0][0] > t + 1e-12:
                t = float(sol.t_events[0][0])
                y = sol.y_events[0][0].copy()
                y[2] = x_E
                s = 1 - s
                events.append((t, "make" if s else "break"))
                t_leave = min(t + 1e-10, t_next)
                y = solve_ivp(
                    lambda _t, yy, s=s: rhs(_t, yy, s),
                    (t, t_leave),
                    y,
                    method="DOP853",
                    rtol=rtol,
                    atol=atol,
                ).y[:, -1]
                t = t_leave
                if t >= t_next:
                    break
                continue
            if sol.status == 1:  # resting on the surface
                sol = solve_ivp(rhs, (t, t_next), y, method="DOP853", rtol=rtol, atol=atol)
            y, t = sol.y[:, -1], t_next
            break
        xs.append(y[2])
    return grid, np.array(xs), np.array([e[0] for e in events]), [e[1] for e in events]


# ----------------------------------------------------------------------------- extended precision
LD = np.longdouble  # x87 80-bit extended on x86-64: eps 1.08e-19


def _expm_ld(M):
    """``e^M`` in extended precision: diagonal balancing, then scaling and squaring of a
    32-term Taylor sum at ``||X|| <= 1`` (few squarings: each one doubles the rounding error)."""
    scale = dgebal(np.asarray(M, dtype=float), permute=0, scale=1)[3].astype(LD)  # powers of 2
    Mb = M / scale[:, None] * scale[None, :]  # D^-1 M D, exactly
    norm = float(np.max(np.sum(np.abs(Mb), axis=0)))
    s = max(0, int(np.ceil(np.log2(norm)))) if norm > 0 else 0
    X = Mb / LD(2) ** s  # ||X|| <= 1: the Taylor tail is below 1/33! = 1e-37
    eye = np.eye(len(M), dtype=LD)
    E = eye.copy()
    for k in range(32, 0, -1):  # Horner: I + X (I + X/2 (I + X/3 (...)))
        E = eye + (X @ E) / LD(k)
    for _ in range(s):
        E = E @ E
    return E * scale[:, None] / scale[None, :]


expm_extended = _expm_ld  # the public name, for tests that need an independent exponential


def reference_extended(ctl, *, k_E, k_f, x_E, x_d, f_d, T, t_end, x0=None):
    """The exact piecewise solution in extended precision (forward integrator only).

    Independent of the float64 codes' rounding (and of forcepos.simulation entirely): the plant
    with its held input is the affine system ``y' = M_s y``, ``y = [x, u, 1]``, stepped by
    ``e^{M_s dt}`` (scaling and squaring in long double) on a grid of ``dt`` at most a tenth of a
    radian of the fastest mode, so that no grid interval holds more than one turning point of
    x_e. A crossing shows as a sign change of ``h = x_e - x_E`` across a grid interval, or as a
    turning point inside one (a sign change of v_e) where ``h`` has the wrong sign; either is
    located by safeguarded Newton on the exact flow to ~1e-19 relative. Accurate to about
    1e-17 m, some hundred times below float64 simulations' rounding; about 0.5 s per simulated
    second. Returns (t, x_e at the samples, contact times, contact kinds), all float64 except the
    contact times (long double).
    """
    p = ctl.plant
    A = (p.A(0.0), p.A(k_E))
    B, D = p.B[:, 0], p.D[:, 0]
    K4, k5 = ctl.gains[:4].astype(LD), LD(ctl.gains[4])
    k_E, k_f, x_E, x_d, f_d, T = (LD(v) for v in (k_E, k_f, x_E, x_d, f_d, T))
    M = []
    for s in (0, 1):
        Ms = np.zeros((6, 6), dtype=LD)
        Ms[:4, :4] = A[s]
        Ms[:4, 4] = B
        Ms[:4, 5] = s * D * k_E * x_E
        M.append(Ms)
    fastest = max(float(np.max(np.abs(np.linalg.eigvals(a)))) for a in A)
    n_grid = max(50, int(np.ceil(float(T) * fastest / 0.1)))
    dt = T / n_grid
    # e^{M_s j dt}, each computed directly (no products of steps, whose rounding would add up
    # and be amplified by the slow integral loop); the last one is e^{M_s T} exactly
    taus = [j * dt for j in range(n_grid)] + [T]
    powers = [[_expm_ld(Ms * tau) for tau in taus] for Ms in M]

    def flow(s, y, tau):
        return _expm_ld(M[s] * tau) @ y

    def locate(s, y_a, a, b, component, target):
        """The instant in (a, b] where ``y[component]`` reaches ``target`` (sign change)."""
        g_a = y_a[component] - target
        lo, hi, tau = LD(0), b - a, (b - a) / 2
        for _ in range(200):
            y = flow(s, y_a, tau)
            g = y[component] - target
            if g == 0:
                return a + tau, y
            if (g > 0) == (g_a > 0):
                lo = tau
            else:
                hi = tau
            dg = (M[s] @ y)[component]
            new = tau - g / dg if dg != 0 else (lo + hi) / 2
            if not lo < new < hi:
                new = (lo + hi) / 2
            if abs(new - tau) <= 4 * np.finfo(LD).eps * (b - a) or hi - lo <= 1e-30:
                return a + new, flow(s, y_a, new)
            tau = new
        raise RuntimeError("no convergence")  # pragma: no cover

    n = int(round(float(t_end) / float(T)))
    x = np.zeros(4, dtype=LD) if x0 is None else np.asarray(x0, dtype=LD).copy()
    q = LD(0)
    s = 1 if x[2] >= x_E else 0
    xs, events = [x[2]], []
    for k in range(n):
        f_e = k_E * (x[2] - x_E) if x[2] >= x_E else LD(0)
        x_i = x_d + k_f * (f_d - f_e)
        u = k5 * q - K4 @ x
        q = q + T * (x_i - x[2])
        y = np.concatenate([x, [u, LD(1)]])
        # the segment starts at grid point j0 with state y0 (after an event: the first grid point
        # after it); y is the state at t_in, grid point j or (after an event) between j and j+1
        j, t_in, j0, y0 = 0, LD(0), 0, y
        while j < n_grid:
            b = taus[j + 1]
            y_b = powers[s][j + 1 - j0] @ y0 if j >= j0 else flow(s, y, b - t_in)
            if j < j0:  # the first grid point after an event starts the segment
                j0, y0 = j + 1, y_b
            sign = 1 if s == 1 else -1  # the sign h keeps in this mode
            h_b = (y_b[2] - x_E) * sign
            crossing = None
            if h_b < 0:
                crossing = locate(s, y, t_in, b, 2, x_E)
            elif (y[3] * sign < 0) != (y_b[3] * sign < 0) and y[3] * sign < 0:
                # a turning point towards the surface inside: does h get there?
                t_turn, y_turn = locate(s, y, t_in, b, 3, LD(0))
                if (y_turn[2] - x_E) * sign < 0:
                    crossing = locate(s, y, t_in, t_turn, 2, x_E)
            if crossing is None:
                y, t_in, j = y_b, b, j + 1
                continue
            t_c, y = crossing
            y = y.copy()
            y[2] = x_E
            s = 1 - s
            events.append((k * T + t_c, "make" if s else "break"))
            t_in = t_c
            j = min(int(t_c / dt), n_grid - 1)  # the grid interval the crossing lies in
            j0 = j + 1  # y_b of the next step comes from flow(), and restarts the segment
        x = y[:4]
        xs.append(x[2])
    return (
        np.arange(n + 1) * float(T),
        np.array(xs, dtype=float),
        np.array([e[0] for e in events], dtype=LD),
        [e[1] for e in events],
    )


def spec_A(plant, k_E):
    """``A(k_E)`` of eqs. (1)-(6), written from SPEC (state ``[x_r, v_r, x_e, v_e]``)."""
    m_r, m_e, c_r, c_s, k_s = plant.m_r, plant.m_e, plant.c_r, plant.c_s, plant.k_s
    return np.array(
        [
            [0, 1, 0, 0],
            [-k_s / m_r, -(c_r + c_s) / m_r, k_s / m_r, c_s / m_r],
            [0, 0, 0, 1],
            [k_s / m_e, c_s / m_e, -(k_s + k_E) / m_e, -c_s / m_e],
        ]
    )


def spec_sample_matrix(ctl, k_E, g, T):
    """SPEC's sample-to-sample matrix in permanent contact, state [x_r, v_r, x_e, v_e, q].

    Written from SPEC's equations: A(k_E) of eqs. (1)-(6), the zero-order hold by expm of
    [[A, B], [0, 0]], u = k5 q - k1 x_r - k2 v_r - k3 x_e - k4 v_e and the forward-rectangle
    integral q[k+1] = q[k] + T (x_i - x_e) with x_i = -k_f k_E x_e (set points and x_E at 0).
    """
    A = spec_A(ctl.plant, k_E)
    aug = np.zeros((5, 5))
    aug[:4, :4] = A
    aug[1, 4] = 1.0 / ctl.plant.m_r
    E = expm(aug * T)
    Phi, Gamma = E[:4, :4], E[:4, 4]
    k = np.asarray(ctl.gains)
    M = np.zeros((5, 5))
    M[:4, :4] = Phi - np.outer(Gamma, k[:4])
    M[:4, 4] = Gamma * k[4]
    M[4, 2] = -T * (1.0 + g)
    M[4, 4] = 1.0
    return M


# ----------------------------------------------------------------------------- loops by hand
def plant_rows_by_hand(ctl, k_E, T=None):
    """The plant's rows of the report's loop, written from eqs. (1)-(9): ``(X, b)`` with
    ``dx/dt = X x + b q`` (continuous, ``X = A(k_E) - B k_{1..4}``, ``b = B k5``) or, sampled
    with the zero-order hold (SPEC), ``x[k+1] = X x[k] + b q[k]`` (``X = Phi - Gamma k_{1..4}``,
    ``b = Gamma k5``, from scipy's expm of ``[[A, B], [0, 0]] T``). Shapes (4, 4) and (4,)."""
    from scipy.linalg import expm

    p = ctl.plant
    K, k5 = ctl.gains[:-1], ctl.gains[-1]
    A, B = p.A(k_E), p.B[:, 0]
    if T is None:
        return A - np.outer(B, K), B * k5
    F = np.zeros((5, 5))
    F[:4, :4], F[:4, 4] = A, B
    E = expm(F * T)
    return E[:4, :4] - np.outer(E[:4, 4], K), E[:4, 4] * k5


def is_stable(M, sampled):
    """Whether all eigenvalues of ``M`` are inside the unit circle (sampled) or the left half-plane."""
    e = np.linalg.eigvals(M)
    return bool(np.max(np.abs(e)) < 1.0) if sampled else bool(np.max(e.real) < 0.0)


# ----------------------------------------------------------------------------- the report's matrices
def A_z(plant, k_E=0.0):
    """The report's integral-augmented state matrix ``[[A(k_E), 0], [C^T, 0]]`` of eqs. (7), (11),
    shape (5, 5), written from SPEC: state ``[x_r, v_r, x_e, v_e, z5]`` with ``z5 = integral of
    x_e dt``. ``A_z(0)`` is ``A_uz``, ``A_z(k_E)`` is ``A_cz``."""
    out = np.zeros((5, 5))
    out[:4, :4] = spec_A(plant, k_E)
    out[4, 2] = 1.0
    return out


def B_z(plant):
    """The augmented input matrix ``[B; 0]`` of eq. (7), shape (5, 1): ``u`` acts on the robot."""
    return np.array([[0.0], [1.0 / plant.m_r], [0.0], [0.0], [0.0]])


def C_z():
    """The augmented output matrix ``C_z^T = [0, 0, 1, 0, 0]`` of eq. (8), shape (1, 5)."""
    return np.array([[0.0, 0.0, 1.0, 0.0, 0.0]])


def D_z(plant):
    """The augmented barrier input matrix ``[D; 0]`` of eq. (11), shape (5, 1): ``k_E x_E``
    acts on the end effector."""
    return np.array([[0.0], [0.0], [0.0], [1.0 / plant.m_e], [0.0]])


def A_cl(ctl, k_E=0.0):
    """The report's closed-loop matrix ``A_z(k_E) - B_z k^T`` of eqs. (10), (11), (14), shape
    (5, 5); ``k_E = 0`` gives the free-motion ``A_uz - B_z k^T`` whose eigenvalues are the
    designed poles."""
    return A_z(ctl.plant, k_E) - B_z(ctl.plant) @ np.asarray(ctl.gains, dtype=float)[None, :]


def plant_zoh(plant, k_E, T):
    """The plant's exact zero-order hold in one mode over ``T`` seconds, from scipy's expm:
    ``[Phi, Gamma, Gamma_D] = expm([[A, B, D], [0, 0, 0]] T)`` with ``x(T) = Phi x(0) + Gamma u
    + Gamma_D w`` (``u``, ``w = k_E x_E`` held). Shapes (4, 4), (4, 1), (4, 1)."""
    M = np.zeros((6, 6))
    M[:4, :4] = spec_A(plant, k_E)
    M[1, 4] = 1.0 / plant.m_r
    M[3, 5] = 1.0 / plant.m_e
    E = expm(M * T)
    return E[:4, :4], E[:4, 4:5], E[:4, 5:6]


def spec_sampled_bound(ctl, k_E, T, g_hi=1e7, n=4000):
    """The largest ``g = k_f k_E`` below which the sampled loop in contact is stable, from
    :func:`spec_sample_matrix` alone: the spectral radius scanned on ``n`` log-spaced gains up
    to ``g_hi``, the first crossing of 1 refined by brentq (to 1e-12 relative). 0.0 when the
    loop is unstable already at ``g = 0+`` (``Go`` unstable), ``inf`` when no crossing is found.
    """
    from scipy.optimize import brentq

    M0 = spec_sample_matrix(ctl, k_E, 0.0, T)

    def radius(g):
        M = M0.copy()
        M[4, 2] -= T * g  # the force loop enters q[k+1] as -T g x_e (see spec_sample_matrix)
        return float(np.max(np.abs(np.linalg.eigvals(M))))

    gains = np.geomspace(1e-6, g_hi, n)
    Ms = np.repeat(M0[None], n, axis=0)
    Ms[:, 4, 2] -= T * gains
    rho = np.max(np.abs(np.linalg.eigvals(Ms)), axis=1)
    if rho[0] >= 1.0:
        return 0.0
    above = np.flatnonzero(rho >= 1.0)
    if not above.size:
        return float("inf")
    j = int(above[0])
    return brentq(lambda g: radius(g) - 1.0, gains[j - 1], gains[j], xtol=1e-14, rtol=1e-12)


def spec_contact_matrix(ctl, k_E, g, actuator_lag=0.0):
    """The continuous loop in permanent contact with the force loop closed (``g = k_f k_E``),
    written from SPEC: state ``[x_r, v_r, x_e, v_e, q]`` with ``A(k_E)`` of eqs. (1)-(6),
    ``u = k5 q - k1 x_r - k2 v_r - k3 x_e - k4 v_e`` (eq. 9) and ``dq/dt = x_i - x_e`` with
    ``x_i = -k_f k_E x_e`` (set points and x_E at 0). With ``actuator_lag = tau > 0`` (s) the
    robot gets ``u_a``, ``tau du_a/dt = u - u_a``: a sixth state."""
    k = np.asarray(ctl.gains, dtype=float)
    n = 6 if actuator_lag > 0 else 5
    M = np.zeros((n, n))
    M[:4, :4] = spec_A(ctl.plant, k_E)
    M[4, 2] = -(1.0 + g)
    law = np.concatenate([-k[:4], [k[4]]])
    if n == 6:
        M[1, 5] = 1.0 / ctl.plant.m_r
        M[5, :5] = law / actuator_lag
        M[5, 5] = -1.0 / actuator_lag
    else:
        M[1, :5] += law / ctl.plant.m_r
    return M


def spec_continuous_bound(ctl, k_E, actuator_lag=0.0, g_hi=1e7, n=4000):
    """The largest ``g = k_f k_E`` below which :func:`spec_contact_matrix` is stable (all
    eigenvalues in the left half-plane): the largest real part scanned on ``n`` log-spaced
    gains up to ``g_hi``, the first crossing of 0 refined by brentq (to 1e-12 relative). 0.0
    when unstable at ``g = 0+``, ``inf`` when no crossing is found."""
    from scipy.optimize import brentq

    def growth(g):
        return float(np.max(np.linalg.eigvals(spec_contact_matrix(ctl, k_E, g, actuator_lag)).real))

    gains = np.geomspace(1e-6, g_hi, n)
    Ms = np.array([spec_contact_matrix(ctl, k_E, g, actuator_lag) for g in gains])
    alpha = np.max(np.linalg.eigvals(Ms).real, axis=1)
    if alpha[0] >= 0.0:
        return 0.0
    above = np.flatnonzero(alpha >= 0.0)
    if not above.size:
        return float("inf")
    j = int(above[0])
    return brentq(growth, gains[j - 1], gains[j], xtol=1e-14, rtol=1e-12)
