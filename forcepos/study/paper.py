"""The report's plant, pole sets, printed numbers and section-5 scenarios, with side-by-side comparisons."""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass, field
from decimal import ROUND_DOWN, ROUND_HALF_UP, Decimal

from .._table import Table
from ..analysis import ForceGainBound
from ..controller import PositionController
from ..design import design_position_controller
from ..options import SCENARIO
from ..plant import Plant
from ..shortcuts import force_gain_bound, force_loop_poles, open_loop_poles, root_locus

__all__ = [
    "COMPARED_DIGITS",
    "PLANT",
    "POLE_SETS",
    "K_E_VALUES",
    "K_F_VALUES",
    "T",
    "Printed",
    "PrintedPole",
    "GAINS",
    "GO_POLES",
    "MAX_G",
    "FORCE_LOOP_POLES",
    "TEXT",
    "Scenario",
    "FIG8",
    "FIG9",
    "FIG10",
    "FIG11",
    "FIG12",
    "FIG13",
    "FIG14",
    "FIG15",
    "SCENARIOS",
    "REPORT_SAYS",
    "ROOT_LOCUS_FIGURES",
    "controller",
    "Comparison",
    "compare_gains",
    "compare_tables",
    "compare_force_loop_poles",
    "compare_all",
    "ScenarioStability",
    "scenario_stability",
    "comparison_table",
    "root_loci",
    "bound",
    "stable_sampled",
    "pole_comparisons",
]

#: The plant of section 5: m_r = 20 kg, m_e = 2 kg, c_r = 500 N s/m, c_s = 5 N s/m, k_s = 3000 N/m.
PLANT = Plant(m_r=20.0, m_e=2.0, c_r=500.0, c_s=5.0, k_s=3000.0)

#: The two pole sets of ``Gp(s)`` (1/s), section 5.
POLE_SETS = {
    1: (-5.0, -9.0, -14.0, -18.0, -20.0),
    2: (-2.0, -4.0, -20.0, -25.0, -30.0),
}

#: Barrier stiffnesses of the tables (N/m).
K_E_VALUES = (1e3, 1e4, 1e5)

#: Force-feedback gains of the simulations (m/N).
K_F_VALUES = (0.02, 0.002)

#: Sampling period of the simulations (s): "the control input u was updated every 10 msec".
T = 0.01


@dataclass(frozen=True)
class Printed:
    """A number as the report prints it, keeping its printed precision.

    ``decimals`` is the number of digits after the decimal point; an integer's trailing zeros are
    taken as not significant (``"27540"`` has ``decimals == -1``).

    Attributes
    ----------
    text : str
        The number as printed (``"-10.4"``, ``"27540"``).
    """

    text: str

    @property
    def value(self) -> float:
        """The printed number as a float."""
        return float(self.text)

    @property
    def decimals(self) -> int:
        """Digits after the decimal point (negative for an integer printed with trailing zeros)."""
        t = self.text.lstrip("+-")
        if "." in t:
            return len(t.split(".")[1])
        stripped = t.rstrip("0")
        return -(len(t) - len(stripped)) if stripped else 0

    def _quantize(self, x: float, rounding) -> Decimal:
        q = Decimal(1).scaleb(-self.decimals)
        return Decimal(repr(float(x))).quantize(q, rounding=rounding)

    def rounded(self, x: float) -> float:
        """``x`` rounded (half away from zero) to the printed precision.

        Parameters
        ----------
        x : float
            The computed number.
        """
        return float(self._quantize(x, ROUND_HALF_UP))

    def truncated(self, x: float) -> float:
        """``x`` truncated (towards zero) to the printed precision.

        Parameters
        ----------
        x : float
            The computed number.
        """
        return float(self._quantize(x, ROUND_DOWN))

    def how(self, x: float) -> str:
        """How the printed text relates to ``x``.

        One of ``"rounded"``, ``"truncated"``, ``"rounded or truncated"`` (both give the printed
        digits), ``"rounded twice"`` (only rounding first to one more digit and then to the
        printed one gives it, e.g. -2.1446 -> -2.145 -> -2.15) or ``"neither"``.

        Parameters
        ----------
        x : float
            The computed number.
        """
        printed = Decimal(self.text)
        r = self._quantize(x, ROUND_HALF_UP) == printed
        t = self._quantize(x, ROUND_DOWN) == printed
        if r or t:
            return {(True, True): "rounded or truncated", (True, False): "rounded"}.get(
                (r, t), "truncated"
            )
        once = Decimal(repr(float(x))).quantize(
            Decimal(1).scaleb(-(self.decimals + 1)), rounding=ROUND_HALF_UP
        )
        twice = once.quantize(Decimal(1).scaleb(-self.decimals), rounding=ROUND_HALF_UP)
        return "rounded twice" if twice == printed else "neither"

    def matches(self, x: float) -> bool:
        """Whether ``x`` reproduces the printed digits (rounded once or twice, or truncated).

        Parameters
        ----------
        x : float
            The computed number.
        """
        return self.how(x) != "neither"

    def __str__(self) -> str:
        return self.text


def _p(*texts):
    return tuple(Printed(t) for t in texts)


@dataclass(frozen=True)
class PrintedPole:
    """A printed pole: real (``im is None``) or a conjugate pair ``re +- j im`` (1/s).

    Attributes
    ----------
    re : Printed
        The printed real part (1/s).
    im : Printed or None
        The printed imaginary part of a pair (1/s); ``None`` for a real pole.
    """

    re: Printed
    im: Printed | None = None

    @classmethod
    def of(cls, re: str, im: str | None = None) -> PrintedPole:
        """Build from the printed texts, e.g. ``PrintedPole.of("-10.4", "30.9")``.

        Parameters
        ----------
        re : str
            The printed real part (1/s).
        im : str, optional
            The printed imaginary part of a pair (1/s).
        """
        return cls(Printed(re), Printed(im) if im is not None else None)

    def __str__(self) -> str:
        return f"{self.re} ± j{self.im}" if self.im is not None else str(self.re)


def _poles(*items):
    return tuple(PrintedPole.of(*(i if isinstance(i, tuple) else (i,))) for i in items)


#: Printed gains ``k1 ... k5`` (section 5), per pole set.
GAINS = {
    1: _p("-356.1", "765", "1827.1", "-1002.5", "3024"),
    2: _p("12276", "1065", "-10881", "-1211.3", "1600"),
}

#: Printed poles of ``Go(s)`` (tables of section 5), per ``(pole set, k_E)``.
GO_POLES = {
    (1, 1e3): _poles("-41.4", ("-10.4", "30.9"), ("-1.9", "1.25")),
    (1, 1e4): _poles("-53.8", ("-4.92", "77.2"), "-2.04", "-0.346"),
    (1, 1e5): _poles("-60.1", ("-1.87", "226.5"), "-2.15", "-0.0343"),
    (2, 1e3): _poles("-46.2", ("-11.8", "28.2"), "-10.9", "-0.255"),
    (2, 1e4): _poles("-58.7", ("-5.45", "76.5"), "-11.3", "-0.0307"),
    (2, 1e5): _poles("-65.7", ("-1.98", "226.4"), "-11.4", "-0.00313"),
}

#: Printed "max k_f k_E" (tables of section 5), per ``(pole set, k_E)``. Printed truncated.
MAX_G = {
    (1, 1e3): Printed("16"),
    (1, 1e4): Printed("185"),
    (1, 1e5): Printed("2041"),
    (2, 1e3): Printed("79"),
    (2, 1e4): Printed("1981"),
    (2, 1e5): Printed("27540"),
}

#: Printed closed-loop poles of the force loop (section 5 text), per ``(pole set, k_E, k_f)``.
FORCE_LOOP_POLES = {
    (1, 1e5, 0.02): _poles("-62.1", ("-1.94", "226.4"), ("-0.021", "11.9")),
    (2, 1e5, 0.02): _poles("-66.7", ("-2.02", "226.4"), ("-5.13", "6.63")),
    (1, 1e5, 0.002): _poles("-60.3", ("-1.87", "226.5"), ("-0.98", "3.71")),
}

#: Other numbers of section 5's text.
TEXT = {
    "k_f k_E of the simulations": Printed("2000"),
    "combined: steady-state position error (mm), delta/(1 + k_f k_E)": Printed("0.001"),
    "pure force, k_f = 0.02: steady-state force error (N), f_d/(1 + k_f k_E)": Printed("0.05"),
    "pure force, k_f = 0.002: steady-state force error (N), f_d/(1 + k_f k_E)": Printed("0.5"),
    "Fig. 10 vs Fig. 8: contact force ratio": Printed("10"),
}


def controller(pole_set: int) -> PositionController:
    """The position controller of pole set 1 or 2 on the report's plant.

    Designed once per pole set and then shared: a controller is immutable (a frozen dataclass
    with read-only arrays).

    Parameters
    ----------
    pole_set : int
        The report's pole set, 1 or 2.
    """
    if pole_set not in POLE_SETS:
        raise ValueError(f"pole_set must be 1 or 2; got {pole_set!r}")
    return _design(POLE_SETS[pole_set])


@functools.cache
def _design(poles: tuple) -> PositionController:
    return design_position_controller(PLANT, poles)


def bound(
    pole_set: int, k_E: float, T: float | None = None, integrator: str = "forward"
) -> ForceGainBound:
    """:func:`force_gain_bound` of a pole set's controller, computed once per set of arguments.

    The analog-integrator bound has no closed form (guarded steps and Newton's method, about
    20 ms); the scenarios, the tables and
    the command line ask for the same few bounds again and again. A ``ForceGainBound`` is a
    frozen dataclass of floats, strings and tuples, so the cached one can be shared.

    Parameters
    ----------
    pole_set : int
        The report's pole set, 1 or 2.
    k_E : float
        Barrier stiffness (N/m).
    T : float or None
        Sampling period (s); ``None`` for the continuous-time loop.
    integrator : {"forward", "analog"}
        How the sampled controller runs its integral.
    """
    if pole_set not in POLE_SETS:
        raise ValueError(f"pole_set must be 1 or 2; got {pole_set!r}")
    return _bound_of(POLE_SETS[pole_set], k_E, T, integrator)


@functools.cache
def _bound_of(poles: tuple, k_E: float, T: float | None, integrator: str) -> ForceGainBound:
    return force_gain_bound(_design(poles), k_E, T=T, integrator=integrator)


# ----------------------------------------------------------------------------- scenarios
@dataclass(frozen=True)
class Scenario(Mapping):
    """One simulation of section 5; unpacks into :func:`forcepos.simulate` keywords.

    ``simulate(FIG8.controller(), **FIG8)`` runs Fig. 8. The report does not print the time span
    of its plots; ``t_end = 5 s`` is this study's choice.

    Attributes
    ----------
    figure : str
        The figure's label (``"Fig. 8"``).
    title : str
        What the figure shows, for plots.
    pole_set : int
        The report's pole set, 1 or 2.
    k_E : float
        Barrier stiffness (N/m).
    k_f : float
        Force-feedback gain (m/N).
    x_E : float
        Barrier location (m).
    x_d : float
        Desired position (m).
    f_d : float
        Desired contact force (N).
    T : float
        Sampling period (s), the report's 10 ms.
    t_end : float
        Length of the run (s), this study's choice.
    x0 : tuple or None
        Initial plant state ``[x_r, v_r, x_e, v_e]`` (m, m/s); ``None``: at rest at 0.
    """

    figure: str
    title: str
    pole_set: int
    k_E: float
    k_f: float
    x_E: float
    x_d: float
    f_d: float
    T: float = T
    t_end: float = 5.0
    x0: tuple | None = field(default=None)

    _KEYS = (*SCENARIO, "T", "t_end", "x0")

    def __getitem__(self, key):
        if key not in self._KEYS:
            raise KeyError(key)
        return getattr(self, key)

    def __iter__(self):
        return iter(self._KEYS)

    def __len__(self):
        return len(self._KEYS)

    def controller(self) -> PositionController:
        """The position controller of this scenario's pole set."""
        return controller(self.pole_set)

    @property
    def g(self) -> float:
        """``k_f k_E`` of the scenario."""
        return self.k_f * self.k_E


def _combined(fig, pole_set, k_E, k_f, note):
    return Scenario(
        figure=fig,
        title=f"{fig}: combined position/force control, pole set #{pole_set}, "
        f"k_E = {k_E:,.0f} N/m, k_f = {k_f:g} m/N{note}",
        pole_set=pole_set,
        k_E=k_E,
        k_f=k_f,
        x_E=0.2,
        x_d=0.202,
        f_d=0.0,
    )


def _pure_force(fig, pole_set, k_f):
    return Scenario(
        figure=fig,
        title=f"{fig}: pure force control, pole set #{pole_set}, k_E = 100,000 N/m, "
        f"k_f = {k_f:g} m/N, f_d = 100 N",
        pole_set=pole_set,
        k_E=1e5,
        k_f=k_f,
        x_E=0.0,
        x_d=0.0,
        f_d=100.0,
    )


FIG8 = _combined("Fig. 8", 1, 1e5, 0.02, "")
FIG9 = _combined("Fig. 9", 2, 1e5, 0.02, "")
FIG10 = _combined("Fig. 10", 1, 1e5, 0.002, " (contact force about 10x larger)")
FIG11 = _combined("Fig. 11", 1, 1e4, 0.02, " (softer barrier)")
FIG12 = _combined("Fig. 12", 1, 1e3, 0.02, " (softer barrier)")
FIG13 = _pure_force("Fig. 13", 1, 0.02)
FIG14 = _pure_force("Fig. 14", 2, 0.02)
FIG15 = _pure_force("Fig. 15", 1, 0.002)

#: All section-5 scenarios by figure number.
SCENARIOS = {
    8: FIG8,
    9: FIG9,
    10: FIG10,
    11: FIG11,
    12: FIG12,
    13: FIG13,
    14: FIG14,
    15: FIG15,
}

#: What section 5 of the report says each figure shows (its words, shortened), to set against
#: the exact runs.
REPORT_SAYS = {
    "Fig. 8": "pole set #1: a harder impact than Fig. 9 and a longer time to settle down after "
    "the bouncing stops (dominant poles -0.021 +- j11.9)",
    "Fig. 9": "pole set #2: a softer impact; the bouncing stops and the contact force never "
    "returns to zero (dominant poles -5.13 +- j6.63)",
    "Fig. 10": "k_f = 0.002: the low-frequency transient improved a bit; the contact force "
    "10 times larger",
    "Fig. 11": "a softer barrier (10,000 N/m) alleviates the impact and the bouncing",
    "Fig. 12": "a softer barrier (1,000 N/m) alleviates the impact and the bouncing",
    "Fig. 13": "a larger oscillation and a longer settling time than Fig. 14 (dominant poles "
    "-0.021 +- j11.9 close to the imaginary axis)",
    "Fig. 14": "settles with a force error of about 0.05 N",
    "Fig. 15": "a force error of about 0.5 N, and a transient still inferior to Fig. 14 "
    "(dominant poles -0.98 +- j3.71)",
}

#: Root-locus figures: (figure, pole set, k_E, printed range of k_f k_E).
ROOT_LOCUS_FIGURES = (
    ("Fig. 6a", 1, 1e3, None),
    ("Fig. 6b", 1, 1e4, None),
    ("Fig. 6c", 1, 1e5, (0.0, 2100.0)),
    ("Fig. 7a", 2, 1e3, (0.0, 80.0)),
    ("Fig. 7b", 2, 1e4, None),
    ("Fig. 7c", 2, 1e5, None),
)


# ----------------------------------------------------------------------------- comparisons
@dataclass(frozen=True)
class Comparison:
    """One printed number beside its computed value.

    Attributes
    ----------
    quantity : str
        What the number is (with units).
    paper : Printed
    computed : float
    how : str
        ``Printed.how(computed)``: rounded, truncated, both, or neither.
    """

    quantity: str
    paper: Printed
    computed: float
    how: str

    @property
    def difference(self) -> float:
        """``computed - paper``."""
        return self.computed - self.paper.value

    @property
    def reproduced(self) -> bool:
        """Whether the computed value gives the printed digits (possibly by rounding twice)."""
        return self.how != "neither"


#: Significant digits a computed value is compared with: its rounding (a gain of 1065 computed as
#: 1065 +- 2e-13, depending on the CPU) must not decide whether the print is "rounded" or
#: "truncated", nor the sign of a zero difference.
COMPARED_DIGITS = 12


def _compare(quantity, printed: Printed, computed: float) -> Comparison:
    computed = float(f"{float(computed):.{COMPARED_DIGITS}g}")
    return Comparison(quantity, printed, computed, printed.how(computed))


def pole_comparisons(label, printed_poles, computed):
    """Match each printed pole to the nearest computed one (upper half-plane for pairs).

    Parameters
    ----------
    label : str
        What the poles are, for the rows (``"set #1, k_E = 1e5"``).
    printed_poles : sequence of PrintedPole
        The poles as the report prints them (1/s).
    computed : ndarray of complex
        The computed poles (1/s).
    """
    rows = []
    remaining = list(computed[computed.imag >= 0])
    for pp in printed_poles:
        target = complex(pp.re.value, pp.im.value if pp.im is not None else 0.0)
        best = min(remaining, key=lambda z: abs(z - target))
        remaining.remove(best)
        if pp.im is None:
            rows.append(_compare(f"{label}: real pole (1/s)", pp.re, best.real))
        else:
            rows.append(_compare(f"{label}: pair, real part (1/s)", pp.re, best.real))
            rows.append(_compare(f"{label}: pair, imaginary part (1/s)", pp.im, best.imag))
    return rows


def compare_gains(pole_set: int) -> list[Comparison]:
    """Printed gains ``k1 .. k5`` of a pole set beside the designed ones.

    Parameters
    ----------
    pole_set : int
        The report's pole set, 1 or 2.
    """
    ctl = controller(pole_set)
    units = ("N/m", "N s/m", "N/m", "N s/m", "N/(m s)")
    return [
        _compare(f"pole set #{pole_set}: k{i + 1} ({u})", printed, k)
        for i, (printed, k, u) in enumerate(zip(GAINS[pole_set], ctl.gains, units))
    ]


def compare_tables(pole_set: int) -> list[Comparison]:
    """The table of a pole set: poles of ``Go(s)`` and max ``k_f k_E`` per ``k_E``.

    Parameters
    ----------
    pole_set : int
        The report's pole set, 1 or 2.
    """
    ctl = controller(pole_set)
    rows = []
    for k_E in K_E_VALUES:
        label = f"pole set #{pole_set}, k_E = {k_E:,.0f} N/m: Go"
        rows += pole_comparisons(label, GO_POLES[pole_set, k_E], open_loop_poles(ctl, k_E))
        rows.append(
            _compare(
                f"pole set #{pole_set}, k_E = {k_E:,.0f} N/m: max k_f k_E (-)",
                MAX_G[pole_set, k_E],
                bound(pole_set, k_E).g_max,
            )
        )
    return rows


def compare_force_loop_poles() -> list[Comparison]:
    """The closed-loop poles printed in section 5 beside the computed ones."""
    rows = []
    for (pole_set, k_E, k_f), printed in FORCE_LOOP_POLES.items():
        label = f"pole set #{pole_set}, k_E = {k_E:,.0f} N/m, k_f = {k_f:g} m/N: force loop"
        rows += pole_comparisons(label, printed, force_loop_poles(controller(pole_set), k_E, k_f))
    return rows


def compare_all() -> list[Comparison]:
    """Every printed number of the tables and the section-5 pole lists, compared."""
    rows = []
    for s in POLE_SETS:
        rows += compare_gains(s)
        rows += compare_tables(s)
    rows += compare_force_loop_poles()
    return rows


# ----------------------------------------------------------------------------- the simulated loops
@dataclass(frozen=True)
class ScenarioStability:
    """Whether the loop a section-5 figure simulates is stable, by each theory.

    Attributes
    ----------
    scenario : Scenario
    g : float
        ``k_f k_E`` of the figure.
    g_max : float
        The report's continuous-time bound (its tables).
    g_max_sampled : float
        The bound of the loop sampled at 10 ms as SPEC defines it (forward-rectangle integral).
    g_max_analog : float
        The bound with an analog integrator inside the 10 ms loop.
    """

    scenario: Scenario
    g: float
    g_max: float
    g_max_sampled: float
    g_max_analog: float

    @property
    def stable_continuous(self) -> bool:
        """Stable by the report's own continuous-time analysis (its tables)."""
        return self.g < self.g_max

    @property
    def stable_sampled(self) -> bool:
        """Stable as the 10 ms controller of SPEC's semantics runs it."""
        return self.g < self.g_max_sampled

    @property
    def note(self) -> str:
        """A sentence for the notebook, next to the figure."""
        f = self.scenario.figure
        if not self.stable_continuous:
            return (
                f"{f} runs k_f k_E = {self.g:g}, above the report's own bound "
                f"{self.g_max:.6g} for this k_E: the loop in contact is unstable even in "
                "continuous time, and what bounds the motion is the unilateral contact (bouncing)."
            )
        if not self.stable_sampled:
            return (
                f"{f} runs k_f k_E = {self.g:g}: within the report's continuous-time bound "
                f"{self.g_max:.6g}, but above the bound {self.g_max_sampled:.6g} of the loop "
                "sampled at 10 ms, so as simulated the loop in contact is unstable."
            )
        return (
            f"{f} runs k_f k_E = {self.g:g}, within both the continuous-time bound "
            f"{self.g_max:.6g} and the 10 ms sampled bound {self.g_max_sampled:.6g}: stable."
        )


def scenario_stability() -> tuple[ScenarioStability, ...]:
    """For each of Figs. 8-15: ``k_f k_E`` against the continuous and sampled bounds.

    The bounds are computed once per pole set and ``k_E`` (four distinct pairs among the eight
    figures) and shared between calls.
    """
    return tuple(
        ScenarioStability(
            scenario=sc,
            g=sc.g,
            g_max=bound(sc.pole_set, sc.k_E).g_max,
            g_max_sampled=bound(sc.pole_set, sc.k_E, sc.T).g_max,
            g_max_analog=bound(sc.pole_set, sc.k_E, sc.T, "analog").g_max,
        )
        for sc in SCENARIOS.values()
    )


def stable_sampled(sc: Scenario) -> bool:
    """:attr:`ScenarioStability.stable_sampled` of ``sc`` without the analog-integrator scan.

    Parameters
    ----------
    sc : Scenario
        A figure of section 5.
    """
    return sc.g < bound(sc.pole_set, sc.k_E, sc.T).g_max


def comparison_table(rows: list[Comparison], title: str = "") -> Table:
    """``paper | computed | difference | printed`` for notebooks and terminals.

    Parameters
    ----------
    rows : list of Comparison
        The comparisons (:func:`compare_gains`, :func:`compare_tables`, ...).
    title : str
        A title above the table.
    """

    def fmt(c: Comparison):
        decimals = max(0, c.paper.decimals + 2)
        return [
            c.quantity,
            c.paper.text,
            f"{c.computed:.{decimals}f}",
            f"{c.difference:+.{decimals}f}",
            c.how,
        ]

    return Table(
        ["quantity", "paper", "computed", "difference", "printed"],
        [fmt(c) for c in rows],
        title=title,
        align=["left", "right", "right", "right", "left"],
    )


def root_loci(pole_set: int, k_f: float = 0.02):
    """The root loci of Figs. 6 (set #1) or 7 (set #2), one per ``k_E`` of the tables.

    Each locus runs over the printed range of ``k_f k_E`` where the report gives one (Figs. 6c,
    7a), else to 1.05 times the bound. Returns ``(figure label, k_E, RootLocus, closed-loop poles
    at k_f)`` per ``k_E``; ``k_f`` defaults to the simulations' 0.02 m/N.

    Parameters
    ----------
    pole_set : int
        The report's pole set, 1 or 2.
    k_f : float
        Force-feedback gain (m/N) of the closed-loop poles marked.
    """
    ctl = controller(pole_set)
    out = []
    for label, s, k_E, printed_range in ROOT_LOCUS_FIGURES:
        if s != pole_set:
            continue
        rl = root_locus(ctl, k_E, printed_range[1] if printed_range else None)
        out.append((label, k_E, rl, force_loop_poles(ctl, k_E, k_f)))
    return out
