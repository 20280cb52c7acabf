"""Confidence intervals for Monte Carlo estimates: Wilson intervals of probabilities, distribution-free intervals of quantiles."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from ._checks import check_integer, check_real

__all__ = [
    "CONFIDENCE",
    "wilson_interval",
    "quantile_interval",
    "QuantileEstimate",
    "check_confidence",
]

#: The confidence level of every interval here.
CONFIDENCE = 0.95


def wilson_interval(successes: int, trials: int, confidence: float = CONFIDENCE) -> tuple:
    """Wilson score interval of a binomial probability.

    The set of ``p`` that the score test does not reject: ``|k/n - p| <= z sqrt(p (1-p) / n)``,
    solved for ``p`` (Wilson 1927). Close to nominal coverage even for ``k = 0`` or ``k = n``.

    Parameters
    ----------
    successes : int
        ``k``, 0 <= k <= n.
    trials : int
        ``n`` >= 1.
    confidence : float
        In (0, 1).

    Returns
    -------
    (float, float)
        Lower and upper bound of ``p``.
    """
    n = check_integer("trials", trials, minimum=1)
    k = check_integer("successes", successes, minimum=0)
    if k > n:
        raise ValueError(f"successes must be <= trials = {n}; got {k}")
    confidence = check_confidence(confidence)
    z = stats.norm.ppf(0.5 + confidence / 2)
    p = k / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def quantile_interval(values, q: float, confidence: float = CONFIDENCE) -> tuple:
    """A distribution-free confidence interval of the ``q`` quantile from order statistics.

    With ``m`` sorted samples ``X_(1) <= ... <= X_(m)`` and ``B ~ Binomial(m, q)`` (how many
    samples fall below the true quantile), ``[X_(l), X_(u)]`` covers it with probability
    ``P(l <= B < u)`` for any continuous distribution. ``l`` is the largest index with
    ``P(B < l) <= (1 - confidence)/2`` and ``u`` the smallest with ``P(B < u) >=
    (1 + confidence)/2``, so the coverage is at least ``confidence``. Too few samples for an
    end: that end is infinite.

    Parameters
    ----------
    values : array_like, shape (m,)
        Finite samples.
    q : float
        In (0, 1).
    confidence : float
        In (0, 1).

    Returns
    -------
    (float, float)
        ``(X_(l), X_(u))``, ``-inf`` / ``inf`` where ``m`` is too small.
    """
    x = np.sort(np.asarray(values, dtype=float))
    if x.ndim != 1 or not np.all(np.isfinite(x)):
        raise ValueError("values must be a 1-D array of finite numbers")
    q = check_real("q", q)
    if not 0 < q < 1:
        raise ValueError(f"q must be in (0, 1); got {q!r}")
    confidence = check_confidence(confidence)
    m = len(x)
    if m == 0:
        return -math.inf, math.inf
    alpha = (1 - confidence) / 2
    j = np.arange(m + 2)
    below = stats.binom.cdf(j - 1, m, q)  # P(B < j) = P(B <= j - 1)
    lows = np.flatnonzero(below <= alpha)
    highs = np.flatnonzero(below >= 1 - alpha)
    low, high = int(lows.max()), int(highs.min())
    return (
        float(x[low - 1]) if low >= 1 else -math.inf,
        float(x[high - 1]) if high <= m else math.inf,
    )


def check_confidence(confidence) -> float:
    """``confidence`` as a float strictly between 0 and 1, else a ValueError naming it.

    Parameters
    ----------
    confidence : float
        A confidence level, e.g. 0.95.
    """
    confidence = check_real("confidence", confidence)
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1); got {confidence!r}")
    return confidence


@dataclass(frozen=True)
class QuantileEstimate:
    """A quantile of the final force error with its distribution-free confidence interval.

    Attributes
    ----------
    q : float
        The quantile's level (e.g. 0.05).
    value : float
        The sample quantile (N), ``numpy.quantile``'s linear interpolation; NaN without samples.
    low, high : float
        The order-statistic interval (N) of :func:`quantile_interval`.
    """

    q: float
    value: float
    low: float
    high: float

    def describe(self) -> str:
        """One line, e.g. ``5 % quantile -0.0012 N (interval -0.003 to 0.001 N)``; ``nan``
        without samples."""
        if math.isnan(self.value):
            return f"{100 * self.q:g} % quantile: no samples"
        return (
            f"{100 * self.q:g} % quantile {self.value:.4g} N (interval {self.low:.4g} to "
            f"{self.high:.4g} N)"
        )
