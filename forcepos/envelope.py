"""The validity envelope: the ranges of the inputs inside which every answer of forcepos is guaranteed to its stated accuracy.

Inside the envelope the functions give correct answers (the exact bounds to
:data:`BOUND_RTOL`, the steady states of eqs. 19-24 to rounding, ...). Outside it they refuse
the input with a ``ValueError`` naming the value, the range and why (:func:`check_envelope`),
rather than return a number that may be wrong. A few corners inside the ranges cannot be both
exact and bounded in time; they are refused too, by the checks named in :data:`CORNERS`.

The table in ``docs/envelope.md`` is :func:`envelope_table`.

Names here are stable: :data:`ENVELOPE`, :class:`Range`, :func:`check_envelope`,
:func:`in_envelope`, :func:`envelope_table`, :data:`BOUND_RTOL`.
"""

from __future__ import annotations

from dataclasses import dataclass

from ._checks import check_real

__all__ = [
    "Range",
    "ENVELOPE",
    "BOUND_RTOL",
    "CORNERS",
    "check_envelope",
    "in_envelope",
    "envelope_table",
]

#: Relative accuracy of the exact bounds in ``g = k_f k_E`` inside the envelope: the loop is
#: stable at ``g_max (1 - BOUND_RTOL)`` and unstable at ``g_max (1 + BOUND_RTOL)`` (checked at run
#: time for the sampled bound; a bound that cannot be certified so is refused).
BOUND_RTOL = 1e-6


@dataclass(frozen=True)
class Range:
    """The accepted values of one input quantity: ``lo <= value <= hi`` (or exactly 0 if ``zero``).

    Attributes
    ----------
    quantity : str
        The report's symbol (``"k_E"``) or a descriptive name (``"position"``).
    lo, hi : float
        The closed range, in ``unit``.
    unit : str
        SI unit, for messages.
    why : str
        Why the limits are where they are, for messages and ``docs/envelope.md``.
    zero : bool
        Whether exactly 0 is accepted besides ``[lo, hi]`` (``k_s = 0``: no sensor spring;
        ``actuator_lag = 0``: no lag).
    open : bool
        Whether ``lo`` itself is excluded (``t_end > 0``).
    """

    quantity: str
    lo: float
    hi: float
    unit: str
    why: str
    zero: bool = False
    open: bool = False

    def contains(self, value: float) -> bool:
        """Whether ``value`` (a float) is accepted.

        Parameters
        ----------
        value : float
            The value, in the range's unit.
        """
        if self.zero and value == 0.0:
            return True
        return (self.lo < value if self.open else self.lo <= value) and value <= self.hi

    def text(self) -> str:
        """The range as text, e.g. ``"1e-05 .. 1 s"`` or ``"0 or 1e-06 .. 100 s"``."""
        unit = f" {self.unit}" if self.unit else ""
        zero = "0 or " if self.zero else ""
        lo = f"> {self.lo:g}" if self.open else f"{self.lo:g}"
        return f"{zero}{lo} .. {self.hi:g}{unit}"


def _r(quantity, lo, hi, unit, why, zero=False, open=False):
    return Range(quantity, float(lo), float(hi), unit, why, zero, open)


#: The envelope, by quantity. Positions (``x_E``, ``x_d``, the initial positions) share
#: ``"position"``; velocities of an initial state ``"velocity"``; ``"pole"`` is the magnitude
#: ``|p|`` of a requested pole of the position loop.
ENVELOPE = {
    r.quantity: r
    for r in (
        _r("m_r", 1e-3, 1e4, "kg", "the masses of a manipulator, from a gram to ten tonnes"),
        _r("m_e", 1e-3, 1e4, "kg", "the masses of a manipulator, from a gram to ten tonnes"),
        _r("c_r", 0.0, 1e6, "N s/m", "dampers up to 1e6 N s/m"),
        _r("c_s", 0.0, 1e6, "N s/m", "dampers up to 1e6 N s/m"),
        _r(
            "k_s",
            1e-3,
            1e9,
            "N/m",
            "a force sensor from a soft spring to a stiff load cell; 0 (no sensor spring) is a "
            "plant but no controller can be designed for it",
            zero=True,
        ),
        _r(
            "k_E",
            0.0,
            1e10,
            "N/m",
            "from no barrier to steel; stiffer barriers ring so fast that the sampled loop's "
            "matrices lose the digits the exact bounds need",
        ),
        _r(
            "k_f",
            0.0,
            1e12,
            "m/N",
            "force-feedback gains up to 1e12 m/N (the loop depends on g = k_f k_E, whose "
            "exact bound is found at any size; this only keeps k_f k_E finite)",
        ),
        _r("k_i", -1e6, 1e6, "m/(N s)", "integral force gains up to 1e6 m/(N s) in magnitude"),
        _r(
            "T",
            1e-5,
            1.0,
            "s",
            "sampling periods from 10 us to 1 s; shorter ones leave the sample-to-sample "
            "matrix so close to the identity that its eigenvalues lose the digits of the "
            "loop's dynamics",
        ),
        _r(
            "t_end",
            0.0,
            1e6,
            "s",
            "runs up to about 11.6 days of simulated time, and of at most the samples a run "
            "holds in memory (t_end / T up to 4,000,000 for the report's loop, fewer for loops "
            "with more states: forcepos.simulation.run.max_samples)",
            open=True,
        ),
        _r(
            "position",
            -1e4,
            1e4,
            "m",
            "positions within 10 km of the origin keep 2e-12 m of absolute resolution (the "
            "spacing of floating-point numbers there); a barrier further away would move the "
            "end effector by the rounding of its position",
        ),
        _r("velocity", -1e6, 1e6, "m/s", "initial velocities up to 1e6 m/s in magnitude"),
        _r("f_d", -1e9, 1e9, "N", "desired forces up to 1e9 N in magnitude"),
        _r(
            "actuator_lag",
            1e-6,
            1e2,
            "s",
            "actuator time constants from 1 us to 100 s",
            zero=True,
        ),
        _r("delay", 0, 100, "samples", "up to 100 samples of delay (one state each)"),
        _r(
            "pole",
            1e-3,
            1e5,
            "1/s",
            "pole magnitudes of the position loop from 1e-3 to 1e5 1/s",
        ),
    )
}

#: Corners inside the ranges that cannot be both exact and bounded in time, refused at run time
#: by the checks that meet them: ``name -> what is refused and why`` (``docs/envelope.md`` gives
#: the measured rates).
CORNERS = {
    "slow loop, fast sampling": (
        "a sampled bound whose loop has its slowest pole times T below about 1e-5: the sample "
        "matrix's eigenvalues sit within 1e-12 of the unit circle, below the rounding of the "
        "spectral radius; refused by the bound's certification "
        "(forcepos.analysis.bounds.BoundPrecisionError) when rounding cannot decide it"
    ),
    "barrier much stiffer than the sensor": (
        "k_E / k_s above about 1e5: the position loop in contact keeps a pole within rounding "
        "of the stability limit, so its stability at k_f = 0 cannot be decided; refused the "
        "same way"
    ),
}


def check_envelope(quantity: str, value, *, name: str | None = None) -> float:
    """``value`` as a float if it is a finite real number inside ``ENVELOPE[quantity]``.

    Parameters
    ----------
    quantity : str
        A key of :data:`ENVELOPE`.
    value : real number
        Python or numpy real number, or a 0-d array.
    name : str, optional
        The argument's name for the message, if not ``quantity`` (``"x_E"`` for a position).

    Raises
    ------
    ValueError
        Naming the argument, the value, the range and why.
    """
    rng = ENVELOPE[quantity]
    name = name or quantity
    value = check_real(name, value)
    unit = f" {rng.unit}" if rng.unit else ""
    positive = (rng.lo > 0.0 or rng.open) and not rng.zero  # 0 itself refused
    if rng.lo >= 0.0 and (value < 0.0 or (value == 0.0 and positive)):
        # the sign first, in the words every check uses ("must be > 0 s")
        sign = ">" if positive else ">="
        raise ValueError(f"{name} must be {sign} 0{unit}; got {value!r}")
    if not rng.contains(value):
        raise ValueError(
            f"{name} = {value:g}{unit} is outside the validity envelope ({name}: "
            f"{rng.text()}): {rng.why} (see forcepos.envelope)"
        )
    return value


def in_envelope(quantity: str, value) -> bool:
    """Whether :func:`check_envelope` accepts ``value``.

    Parameters
    ----------
    quantity : str
        A key of :data:`ENVELOPE` (``"k_E"``, ``"T"``, ``"position"``, ...).
    value : float
        The value, in the quantity's unit.
    """
    try:
        check_envelope(quantity, value)
    except ValueError:
        return False
    return True


def envelope_table() -> list:
    """The envelope as rows ``(quantity, range, why)``, in :data:`ENVELOPE`'s order."""
    return [(r.quantity, r.text(), r.why) for r in ENVELOPE.values()]
