"""The free-motion step response of the position loop ``Gp(s)`` (eq. 10), exact at its instants."""

from __future__ import annotations

import numpy as np

from .._checks import check_controller, check_integer
from ..envelope import check_envelope
from ..loop import Loop, flow_map

__all__ = ["gp_step_response", "MAX_RESPONSE_POINTS"]

#: Largest ``n`` :func:`gp_step_response` accepts: its two float arrays then take 160 MB, and
#: stepping them takes about 10 s (one 7x7 matrix-vector product per instant).
MAX_RESPONSE_POINTS = 10_000_000


def gp_step_response(ctl, t_end: float | None = None, n: int = 501):
    """Exact unit-step response of the free-motion position loop ``Gp(s)`` (eq. 10).

    The loop of Fig. 3 (:class:`forcepos.loop.Loop` with no barrier and a unit command
    ``x_i = x_d = 1``, the continuous-time controller): its state ``w = [x; q; 1]`` obeys
    ``dw/dt = M w`` and is stepped exactly on a uniform grid by ``w_{k+1} = expm(M dt) w_k``.

    Parameters
    ----------
    ctl : PositionController
    t_end : float, optional
        Duration (s); default ``10 / min|Re p_i|`` (settled to 0.03 % for the report's pole
        sets; repeated poles settle more slowly: 3 % for five poles at -5 1/s).
    n : int
        Number of instants, 2 to :data:`MAX_RESPONSE_POINTS`.

    Returns
    -------
    t : ndarray, shape (n,)
        Times (s), uniform from 0.
    y : ndarray, shape (n,)
        ``x_e`` per unit of ``x_i`` (m/m); tends to ``Gp(0) = 1``.
    """
    check_controller(ctl)
    n = check_integer("n", n, minimum=2)
    if n > MAX_RESPONSE_POINTS:
        raise ValueError(
            f"n must be at most {MAX_RESPONSE_POINTS:,} instants (two float arrays of 160 MB, "
            f"about 10 s to step); got {n:,}"
        )
    if t_end is None:
        t_end = 10.0 / float(np.min(np.abs(np.real(ctl.poles))))
    t_end = check_envelope("t_end", t_end)
    loop = Loop(ctl, k_E=0.0, x_d=1.0).hybrid()
    t = np.linspace(0.0, t_end, n)
    E = flow_map(loop.flow[0], t[1] - t[0])
    w = np.zeros(len(loop.names))
    w[loop.index("one")] = 1.0
    i = loop.index("x_e")
    y = np.empty(len(t))
    for k in range(len(t)):
        y[k] = w[i]
        w = E @ w
    return t, y
