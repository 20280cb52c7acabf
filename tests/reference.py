"""An independent reference simulator for the tests: scipy's solve_ivp with event location.

Contacts shorter than 1e-10 s would be missed (see the restart below); the simulations compared
have none.

Written from SPEC's sampled-data semantics, sharing nothing with forcepos.simulation but the
plant matrices of forcepos.model: for each sample the controller computes u[k] and q[k+1] from
the state at t_k; the plant is integrated over the sample by DOP853 and restarted at every
crossing of x_e = x_E in the other mode (direction-specific events, so a restart exactly on the
surface does not find the crossing it starts from).
"""

import numpy as np
from scipy.integrate import solve_ivp


def _direction(A, w, x, thresholds=(1e-12, 1e-8, 1e-5, 1e-2, 1e1)):
    """Sign (+1, -1, or 0 at rest) of the first clearly nonzero time derivative of x_e at x."""
    d = A @ x + w
    for tol in thresholds:
        if abs(d[2]) > tol:
            return np.sign(d[2])
        d = A @ d
    return 0.0


def reference(
    ctl, *, k_E, k_f, x_E, x_d, f_d, T, t_end, x0=None, rtol=1e-12, atol=1e-14, integrator="forward"
):
    """Returns (t, x_e at the samples, contact times, contact kinds)."""
    p = ctl.plant
    A = (p.A(0.0), p.A(k_E))
    B, D = p.B[:, 0], p.D[:, 0]
    K4, k5 = ctl.gains[:4], ctl.gains[4]
    n = int(round(t_end / T))
    x = np.zeros(4) if x0 is None else np.asarray(x0, float).copy()
    q = 0.0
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
                dq = (x_d + k_f * (f_d - fe) - y[2]) if integrator == "continuous" else 0.0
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
        if integrator == "continuous":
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
