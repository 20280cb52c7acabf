"""The explorers' controls: slider ranges, slider and dropdown factories on log grids, range checks, readout text."""

from __future__ import annotations

import html
import math

import ipywidgets as widgets

from .. import plots
from .._checks import check_real

__all__ = [
    "POLE_RANGE",
    "K_E_RANGE",
    "K_F_RANGE",
    "T_RANGE",
    "F_D_RANGE",
    "DELTA_RANGE",
    "T_END_RANGE",
    "PAIR_DAMPING_RANGE",
    "INTEGRATOR_OPTIONS",
    "LABELS",
    "CONTROL_STYLE",
    "control_label",
    "control_key",
    "check_range",
    "log_slider",
    "linear_slider",
    "dropdown",
    "readout_html",
    "pole_text",
    "sampling_text",
    "run_length",
    "bound_note",
    "loop_text",
]

#: Range of the pole sliders: magnitudes ``|p_i|`` (1/s) of the real poles ``p_i = -|p_i|``.
POLE_RANGE = (1e-2, 1e4)
#: Range of the barrier stiffness slider ``k_E`` (N/m).
K_E_RANGE = (1e2, 1e6)
#: Range of the force-feedback gain slider ``k_f`` (m/N).
K_F_RANGE = (1e-5, 1.0)
#: Range of the sampling-period slider ``T`` (s).
T_RANGE = (1e-3, 5e-2)
#: Range of the desired-force slider ``f_d`` (N).
F_D_RANGE = (0.0, 500.0)
#: Range of the position-error slider ``delta = x_d - x_E`` (m; the slider shows mm).
DELTA_RANGE = (-5e-3, 1e-2)
#: Range of the pole sliders' complex pair's damping ratio (dimensionless).
PAIR_DAMPING_RANGE = (0.05, 1.0)

#: Range of the run-length slider ``t_end`` (s).
T_END_RANGE = (1.0, 60.0)
#: The choices of the ``integrator`` dropdown: how a sampled controller forms the integral of
#: eq. (9) (:data:`forcepos.loop.INTEGRATORS`).
INTEGRATOR_OPTIONS = (("forward sum", "forward"), ("analog", "analog"))

#: What each control shows, as its label (``description``): the quantity and its unit. The
#: explorers find a control by its key (``controls[key]``); :func:`control_key` goes back.
LABELS = {
    **{f"p{i}": f"|p{i}| (1/s)" for i in range(1, 10)},
    "k_E": "k_E (N/m)",
    "k_f": "k_f (m/N)",
    "T": "T (s)",
    "f_d": "f_d (N)",
    "delta": "δ (mm)",
    "t_end": "run (s)",
    "pole_set": "pole set",
    # how a sampled controller integrates x_i - x_e (eq. 9); not notebook 06's force integral
    "integrator": "integrator",
    # notebook 06's explorer (section IV's parts)
    "integral": "force k_i/s",
    "k_i": "k_i (m/(N s))",
    "f_res": "f_res (N)",
    "tau": "lag τ (s)",
    "obs_a": "obs. a (1/s)",
    "obs_k_E": "obs. k_E (×k_E)",
    # notebook 07's explorer
    "delay": "delay (samples)",
    "settling": "spec t_s (s)",
    "domain": "design",
    # notebook 08's explorer
    "k_E_low": "k_E low (N/m)",
    "k_E_high": "k_E high (N/m)",
    "x_E_spread": "±x_E (mm)",
    "n": "runs",
    # the complex pole pair of the pole sliders (p1, p2)
    "pair": "complex pair",
    "zeta": "damping ζ",
}
_KEYS = {label: key for key, label in LABELS.items()}

#: Three columns of controls fit a 1000-px notebook column; every label fits its width.
_SLIDER_LAYOUT = {"width": "320px"}
_STYLE = {"description_width": "8.5em"}
#: What an explorer's own controls (a checkbox, an integer slider) share with the factories'.
CONTROL_STYLE = _STYLE


def control_label(key: str) -> str:
    """The label a control shows for ``key`` (``"k_f"`` -> ``"k_f (m/N)"``); ``key`` itself if
    it has none in :data:`LABELS`.

    Parameters
    ----------
    key : str
    """
    return LABELS.get(key, key)


def control_key(label: str) -> str:
    """The key of the control labelled ``label`` (the inverse of :func:`control_label`).

    Parameters
    ----------
    label : str
    """
    return _KEYS.get(label, label)


# ----------------------------------------------------------------------------- controls
def check_range(name: str, value, lo: float, hi: float, unit: str) -> float:
    """Return ``value`` as a float if it lies in ``[lo, hi]``, else raise ``ValueError``.

    Parameters
    ----------
    name : str
        The argument's name, for the message.
    value : float
        Must be a finite real number.
    lo, hi : float
        The range (a slider's), in ``unit``.
    unit : str
        Unit of ``value``, for the message (e.g. ``"N/m"``).

    Returns
    -------
    float
    """
    value = check_real(name, value)
    if not lo <= value <= hi:
        raise ValueError(f"{name} must lie in [{lo:g}, {hi:g}] {unit}; got {value!r}")
    return value


def _log_grid(rng, step, anchors):
    """``(min, max, step)`` exponents of a log slider whose grid holds every value in ``anchors``.

    The browser's slider puts its handle on the grid ``min + k step`` (in the exponent) and, with
    ``continuous_update``, sends that grid value back to the kernel as soon as it is shown: a
    value off the grid would silently become another (the report's pole 9 1/s would turn into
    8.913 1/s). The step is adjusted (to within a few per cent) so that the anchors, e.g. the
    same slider's values in pole sets #1 and #2, are all grid points, and the range is widened
    to whole steps around ``rng``.
    """
    logs = sorted({math.log10(a) for a in anchors})
    origin = logs[0]
    if len(logs) > 1:
        span = logs[-1] - logs[0]
        step = span / max(1, round(span / step))
    lo = origin - math.ceil((origin - math.log10(rng[0])) / step - 1e-9) * step
    hi = origin + math.ceil((math.log10(rng[1]) - origin) / step - 1e-9) * step
    return lo, hi, step


def log_slider(name, value, rng, tooltip, *, anchors, fmt=".4g", step=0.01):
    """A base-10 log slider over at least ``rng`` whose grid holds every value in ``anchors``.

    Parameters
    ----------
    name : str
        Its key; the slider shows :func:`control_label` of it.
    value : float
        Initial value (> 0).
    rng : (float, float)
        Range to cover (> 0); widened to whole grid steps.
    tooltip : str
    anchors : sequence of float
        Values (> 0) that must be grid points, e.g. the report's values of this slider.
    fmt : str
        ``readout_format``.
    step : float
        Approximate step in the exponent; adjusted so that the anchors lie on the grid.

    Returns
    -------
    ipywidgets.FloatLogSlider
        With ``continuous_update`` (it updates while dragged).
    """
    lo, hi, step = _log_grid(rng, step, anchors)
    return widgets.FloatLogSlider(
        value=value,
        base=10,
        min=lo,
        max=hi,
        step=step,
        description=control_label(name),
        readout_format=fmt,
        tooltip=tooltip,
        continuous_update=True,
        style=_STYLE,
        layout=_SLIDER_LAYOUT,
    )


def linear_slider(name, value, rng, unit, tooltip, *, step, fmt):
    """A linear slider over ``rng``; ``value`` is checked to lie in it.

    Parameters
    ----------
    name : str
        Its key; the slider shows :func:`control_label` of it.
    value : float
        Initial value, in ``rng`` (else ``ValueError``, see :func:`check_range`).
    rng : (float, float)
        Range, in ``unit``.
    unit : str
        Unit of ``value``, for the error message.
    tooltip : str
    step : float
        Step (``unit``).
    fmt : str
        ``readout_format``.

    Returns
    -------
    ipywidgets.FloatSlider
    """
    return widgets.FloatSlider(
        value=check_range(name, value, *rng, unit),
        min=rng[0],
        max=rng[1],
        step=step,
        description=control_label(name),
        readout_format=fmt,
        tooltip=tooltip,
        style=_STYLE,
        layout=_SLIDER_LAYOUT,
    )


def dropdown(name, options, value, tooltip):
    """A dropdown in the explorers' style.

    Parameters
    ----------
    name : str
        Its key; the dropdown shows :func:`control_label` of it.
    options : sequence of (str, object)
        Label and value of each choice.
    value : object
        Initial value, one of the options' values.
    tooltip : str

    Returns
    -------
    ipywidgets.Dropdown
    """
    return widgets.Dropdown(
        options=options,
        value=value,
        description=control_label(name),
        tooltip=tooltip,
        style=_STYLE,
        layout={"width": "320px"},
    )


# ----------------------------------------------------------------------------- readout text
def readout_html(
    g: float,
    g_max,
    g_max_sampled,
    verdict: str,
    *,
    ok=None,
    rows=(),
    notes=("", ""),
    subject: str = "",
) -> str:
    """The readout of every explorer, as HTML with the browser tests' span classes.

    ``<span class="fp-g">`` holds ``f"{g:.6g}"`` (the current ``k_f k_E``),
    ``<span class="fp-g-max">`` the continuous bound ``f"{g_max:.6g}"``,
    ``<span class="fp-g-max-sampled">`` the sampled bound (or ``n/a``) and
    ``<span class="fp-verdict">`` the verdict text (``forcepos.stability(...).message``, or why
    there is none). Each span holds text only; ``rows`` adds ``(label, text, css_class)`` lines.

    Parameters
    ----------
    g : float
        ``k_f k_E`` (dimensionless).
    g_max, g_max_sampled : float or None
        Bounds; ``None`` shows ``n/a``.
    verdict : str
    ok : bool or None
        Colour of the verdict line (green stable, red unstable/failed).
    rows : sequence of (str, str, str)
    notes : (str, str)
        Words after each bound, outside its span (:func:`bound_note`: a bound of 0 is a loop
        unstable at ``k_f = 0``).
    subject : str
        What the verdict is for (the loop and barrier), before its span.
    """

    def num(x):
        return "n/a" if x is None or math.isnan(x) else f"{x:.6g}"

    def note(text):
        return f" <i>({html.escape(text)})</i>" if text else ""

    color = plots.VERDICT_COLORS[ok]
    lead = f"{html.escape(subject)}: " if subject else ""
    lines = [
        f'<b>k_f k_E</b> = <span class="fp-g">{num(g)}</span> &nbsp; '
        f'<b>max k_f k_E</b>: continuous <span class="fp-g-max">{num(g_max)}</span>'
        f"{note(notes[0])}, "
        f'sampled <span class="fp-g-max-sampled">{num(g_max_sampled)}</span>{note(notes[1])}',
        f'{lead}<b style="color:{color}"><span class="fp-verdict">{html.escape(verdict)}</span></b>',
    ]
    for label, text, css in rows:
        lines.append(f'{html.escape(label)}: <span class="{css}">{html.escape(text)}</span>')
    return '<div style="line-height:1.45">' + "<br>".join(lines) + "</div>"


def bound_note(bound) -> str:
    """What a bound's number does not say: ``""``, or for a loop unstable already at
    ``k_f = 0`` (``g_max = 0``) ``"unstable at k_f = 0; stable for 12.3 < k_f k_E < 456"``.

    Parameters
    ----------
    bound : ForceGainBound or None
    """
    if bound is None or getattr(bound, "k_E", 0.0) == 0.0 or bound.stable_at_zero:
        return ""
    spans = ", ".join(f"{lo:.4g} < k_f k_E < {hi:.4g}" for lo, hi in bound.intervals)
    return f"unstable at k_f = 0; stable for {spans}" if spans else "unstable at every k_f >= 0"


def loop_text(k_E: float, k_f: float, T, integrator: str = "forward") -> str:
    """The loop a verdict is for: ``"in contact at k_E = 100,000 N/m, k_f = 0.02 m/N, sampled,
    T = 10 ms"``.

    Parameters
    ----------
    k_E : float
        Barrier stiffness (N/m).
    k_f : float
        Force-feedback gain (m/N).
    T : float or None
        Sampling period (s).
    integrator : str
        The sampled controller's integrator (named unless ``"forward"``).
    """
    how = "" if T is None or integrator == "forward" else f", {integrator} integrator"
    return f"in contact at k_E = {k_E:,.0f} N/m, k_f = {k_f:.4g} m/N, {sampling_text(T)}{how}"


def pole_text(p) -> str:
    """A pole as the readouts show it: ``"-4.5"`` or ``"-0.5 ± j226"`` (4 significant digits).

    Parameters
    ----------
    p : complex
        The pole (1/s); the sign of its imaginary part is not shown.
    """
    p = complex(p)
    if p.imag == 0:
        return f"{p.real:.4g}"
    return f"{p.real:.4g} ± j{abs(p.imag):.4g}"


def run_length(t_end: float, T) -> float:
    """``t_end`` rounded to a whole number (at least one) of sampling periods (s).

    A run of a sampled loop must end on a sample; the explorers' runs are as long as asked to
    within half a period, whatever period the ``T`` slider is at.

    Parameters
    ----------
    t_end : float
        The run length asked for (s).
    T : float or None
        Sampling period (s); ``None`` (continuous controller): the simulation's output step of
        1 ms.
    """
    step = 1e-3 if T is None else float(T)
    return max(1, round(float(t_end) / step)) * step


def sampling_text(T) -> str:
    """The controller a setting uses: ``"continuous controller"`` or ``"sampled, T = 10 ms"``.

    Parameters
    ----------
    T : float or None
        Sampling period (s); ``None`` for the continuous-time controller.
    """
    return "continuous controller" if T is None else f"sampled, T = {T * 1e3:.4g} ms"
