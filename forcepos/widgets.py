"""Live explorers for the notebooks: ipywidgets controls wired to the forcepos core and to forcepos.plots."""

from __future__ import annotations

import base64
import html
import io
import math
import time
from collections import OrderedDict
from dataclasses import dataclass, field

import ipywidgets as widgets
import numpy as np
from matplotlib.ticker import LogLocator

from . import paper, plots
from ._checks import check_array_finite, check_plant, check_positive, check_real
from .analysis import (
    ForceGainBound,
    Verdict,
    force_gain_bound,
    force_loop_poles,
    gp_step_response,
    open_loop_poles,
    root_locus,
    stability,
)
from .design import PositionController, design_position_controller
from .model import Plant
from .simulation import SimulationResult, simulate

__all__ = [
    "Explorer",
    "PositionDesignExplorer",
    "ForceLoopExplorer",
    "SimulationExplorer",
    "readout_html",
    "POLE_RANGE",
    "K_E_RANGE",
    "K_F_RANGE",
    "T_RANGE",
    "F_D_RANGE",
    "DELTA_RANGE",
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
#: Range of the position-error slider ``delta = x_d - x_E`` (m).
DELTA_RANGE = (-5e-3, 1e-2)

_PRESETS = [("set #1", 1), ("set #2", 2), ("custom", "custom")]
#: What a pole_set that is neither a preset's number nor five poles in the sliders' range gets.
_BAD_POLE_SET = (
    "pole_set must be 1, 2 or a sequence of 5 real poles p_i with {lo:g} <= -p_i <= {hi:g} 1/s "
    "(the sliders' range); got {value!r}"
)
_SLIDER_LAYOUT = {"width": "340px"}
_STYLE = {"description_width": "4.5em"}
_GAIN_UNITS = ("N/m", "N s/m", "N/m", "N s/m", "N/(m s)")


# ----------------------------------------------------------------------------- computing helpers
def readout_html(g: float, g_max, g_max_sampled, verdict: str, *, ok=None, rows=()) -> str:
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
    """

    def num(x):
        return "n/a" if x is None else f"{x:.6g}"

    color = plots.VERDICT_COLORS[ok]
    lines = [
        f'<b>k_f k_E</b> = <span class="fp-g">{num(g)}</span> &nbsp; '
        f'<b>max k_f k_E</b>: continuous <span class="fp-g-max">{num(g_max)}</span>, '
        f'sampled <span class="fp-g-max-sampled">{num(g_max_sampled)}</span>',
        f'<b style="color:{color}"><span class="fp-verdict">{html.escape(verdict)}</span></b>',
    ]
    for label, text, css in rows:
        lines.append(f'{html.escape(label)}: <span class="{css}">{html.escape(text)}</span>')
    return '<div style="line-height:1.45">' + "<br>".join(lines) + "</div>"


# ----------------------------------------------------------------------------- small machinery
class _Memo:
    """A small least-recently-used cache: ``get(key, compute)``."""

    def __init__(self, size: int = 64):
        self._data: OrderedDict = OrderedDict()
        self.size = size

    def get(self, key, compute):
        if key in self._data:
            self._data.move_to_end(key)
            return self._data[key]
        value = compute()
        self._data[key] = value
        if len(self._data) > self.size:
            self._data.popitem(last=False)
        return value


def _check_range(name: str, value, lo: float, hi: float, unit: str) -> float:
    value = check_real(name, value)
    if not lo <= value <= hi:
        raise ValueError(f"{name} must lie in [{lo:g}, {hi:g}] {unit}; got {value!r}")
    return value


def _check_pole_set(pole_set):
    """``(preset, magnitudes)`` for 1, 2 or five real negative poles."""
    if isinstance(pole_set, (int, np.integer)) and not isinstance(pole_set, bool):
        if pole_set not in paper.POLE_SETS:
            raise ValueError(
                f"pole_set must be 1, 2 or a sequence of 5 negative real poles (1/s); got {pole_set!r}"
            )
        return int(pole_set), tuple(-p for p in paper.POLE_SETS[pole_set])
    lo, hi = POLE_RANGE
    try:
        poles = check_array_finite("pole_set", pole_set, shape=(5,))
    except (TypeError, ValueError):
        raise ValueError(_BAD_POLE_SET.format(lo=lo, hi=hi, value=pole_set)) from None
    if not np.all((-poles >= lo) & (-poles <= hi)):
        raise ValueError(_BAD_POLE_SET.format(lo=lo, hi=hi, value=pole_set))
    mags = tuple(float(-p) for p in poles)
    return _match_preset(mags), mags


def _match_preset(mags) -> int | str:
    for key, preset in paper.POLE_SETS.items():
        if np.allclose(mags, [-p for p in preset], rtol=1e-9, atol=0):
            return key
    return "custom"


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


def _log_slider(name, value, rng, tooltip, *, anchors, fmt=".4g", step=0.01):
    lo, hi, step = _log_grid(rng, step, anchors)
    return widgets.FloatLogSlider(
        value=value,
        base=10,
        min=lo,
        max=hi,
        step=step,
        description=name,
        readout_format=fmt,
        tooltip=tooltip,
        continuous_update=True,
        style=_STYLE,
        layout=_SLIDER_LAYOUT,
    )


def _linear_slider(name, value, rng, unit, tooltip, *, step, fmt):
    """A linear slider over ``rng``; ``value`` is checked to lie in it."""
    return widgets.FloatSlider(
        value=_check_range(name, value, *rng, unit),
        min=rng[0],
        max=rng[1],
        step=step,
        description=name,
        readout_format=fmt,
        tooltip=tooltip,
        style=_STYLE,
        layout=_SLIDER_LAYOUT,
    )


def _dropdown(name, options, value, tooltip):
    return widgets.Dropdown(
        options=options,
        value=value,
        description=name,
        tooltip=tooltip,
        style=_STYLE,
        layout={"width": "200px"},
    )


def _fit(text: str, width: int) -> str:
    """``text`` cut to ``width`` characters (the figure's line; the readout has it whole)."""
    return text if len(text) <= width else text[: width - 1] + "\u2026"


def _t_text(T) -> str:
    return "continuous controller" if T is None else f"sampled, T = {T * 1e3:.4g} ms"


# ----------------------------------------------------------------------------- the base class
@dataclass
class _State:
    """What every explorer's update holds: the settings, the design, the bounds and the verdict."""

    poles: tuple
    k_E: float
    k_f: float
    T: float | None
    error: str | None = None
    ctl: PositionController | None = None
    bound: ForceGainBound | None = None
    bound_sampled: ForceGainBound | None = None
    verdict: Verdict | None = None

    @property
    def g(self) -> float:
        """``k_f k_E`` (dimensionless)."""
        return self.k_f * self.k_E


class Explorer:
    """What every explorer has: controls, a readout, one persistent figure, and :meth:`update`.

    Not used directly: :class:`ForceLoopExplorer`, :class:`PositionDesignExplorer` and
    :class:`SimulationExplorer` build on it. Each control's observer calls :meth:`update`, which
    recomputes only what the changed value affects (designs, loci, bounds and runs are cached by
    the values they depend on), moves the existing artists (``set_data``) and asks the canvas
    for a redraw (``draw_idle``); no figure is created after construction.

    Attributes
    ----------
    widget : ipywidgets.VBox
        Controls, readout and figure, to display (the explorer itself displays as it too).
    controls : dict of str -> ipywidgets control
        By name; each control's ``description`` is its name. The pole sliders ``p1`` .. ``p5``
        hold magnitudes ``|p_i|`` (1/s) of the real poles ``p_i = -|p_i|``; ``pole_set`` is
        ``1``, ``2`` or ``"custom"``; ``k_E`` (N/m), ``k_f`` (m/N) and ``T`` (s) are log
        sliders; ``continuous`` selects the continuous-time controller (``T = None``).
    readout : ipywidgets.HTML
        CSS class ``fp-readout``; spans ``fp-g``, ``fp-g-max``, ``fp-g-max-sampled`` and
        ``fp-verdict`` as :func:`readout_html` describes, plus explorer-specific lines.
    figure : matplotlib.figure.Figure
        The one figure, an ipympl canvas under ``%matplotlib widget``.
    axes : tuple of Axes
    artists : dict or dataclass
        The artists of :mod:`forcepos.plots` the explorer updates.
    state
        The values of the last update (controller, bounds, verdict, locus or run, ...).
    auto_draw : bool
        Whether a control change redraws the canvas (``False`` to time the callback alone).
    last_update_ms : float
        Duration of the last :meth:`update` without the canvas draw (ms).
    last_error : Exception or None
        The last unexpected exception a control change raised (shown in the readout, not raised).
    """

    #: The class of :attr:`state` (a ``_State`` with the explorer's own fields).
    _state_type = _State

    def __init__(self, plant: Plant):
        self.plant = check_plant(plant)
        self.controls: dict = {}
        self.readout = widgets.HTML()
        self.readout.add_class("fp-readout")
        self.figure = None
        #: Whether a control change redraws the canvas (``False`` for timing the callback alone).
        self.auto_draw = True
        #: Time of the last :meth:`update` without the canvas draw (ms).
        self.last_update_ms = math.nan
        #: The last exception a control change caused outside the expected verdicts, if any.
        self.last_error = None
        self._batch = 0
        self._widget = None
        self._image = None
        self._designs = _Memo(256)
        self._bound_memo = _Memo(128)

    # -- controls ----------------------------------------------------------------------------
    def _add_pole_controls(self, pole_set):
        """The ``pole_set`` preset and the sliders ``p1`` .. ``p5``; ``pole_set`` is checked."""
        preset, mags = _check_pole_set(pole_set)
        self.controls["pole_set"] = _dropdown(
            "pole_set", _PRESETS, preset, "the report's pole sets of Gp(s) (section 5), or custom"
        )
        for i, m in enumerate(mags):
            name = f"p{i + 1}"
            self.controls[name] = _log_slider(
                name,
                m,
                POLE_RANGE,
                f"|{name}| (1/s): pole {name} = -|{name}| of Gp(s), eq. (10)",
                anchors=[-paper.POLE_SETS[k][i] for k in paper.POLE_SETS],
                step=0.005,
            )

    def _add_gain_controls(self, k_E, k_f, T):
        """The sliders ``k_E``, ``k_f``, ``T`` and the ``continuous`` box; the values are checked."""
        k_E = _check_range("k_E", k_E, *K_E_RANGE, "N/m")
        k_f = _check_range("k_f", k_f, *K_F_RANGE, "m/N")
        if T is not None:
            T = _check_range("T", T, *T_RANGE, "s")
        self.controls["k_E"] = _log_slider(
            "k_E",
            k_E,
            K_E_RANGE,
            "barrier stiffness k_E (N/m)",
            anchors=paper.K_E_VALUES,
            fmt=",.0f",
        )
        self.controls["k_f"] = _log_slider(
            "k_f", k_f, K_F_RANGE, "force-feedback gain k_f (m/N)", anchors=paper.K_F_VALUES
        )
        self.controls["T"] = _log_slider(
            "T",
            paper.T if T is None else T,
            T_RANGE,
            "sampling period T (s)",
            anchors=[paper.T, 1e-3],
            fmt=".3g",
            step=0.005,
        )
        self.controls["continuous"] = widgets.Checkbox(
            value=T is None,
            description="continuous",
            tooltip="continuous-time controller (T = None), as in the report's analysis",
            indent=False,
        )

    def _on_change(self, change):
        if self._batch:
            return
        try:
            self._batch += 1
            try:
                self._control_changed(change["owner"].description, change["new"])
            finally:
                self._batch -= 1
            self.update(draw=self.auto_draw)
        except Exception as err:  # a slider callback must leave the explorer usable
            self.last_error = err
            self._show_internal_error(err)

    def _control_changed(self, name, value):
        """Preset logic before an update: a preset chosen loads its values."""
        self._set_values(self._preset_values(name, value))

    def _preset_values(self, name, value) -> dict:
        """The control values that choosing ``value`` for control ``name`` loads (maybe none)."""
        if name == "pole_set" and value != "custom":
            return {f"p{i + 1}": -p for i, p in enumerate(paper.POLE_SETS[value])}
        return {}

    def _set_values(self, values: dict):
        """Set several controls without an update per control (the caller updates once)."""
        self._batch += 1
        try:
            for name, value in values.items():
                self.controls[name].value = value
        finally:
            self._batch -= 1

    def _sync_controls(self):
        """Make the controls agree: ``T`` disabled with the continuous controller, the presets."""
        self.controls["T"].disabled = bool(self.controls["continuous"].value)
        self._sync_presets()

    def _sync_presets(self):
        """Show ``pole_set`` as the preset the pole sliders match, or ``custom``."""
        if "pole_set" in self.controls:
            mags = [self.controls[f"p{i}"].value for i in range(1, 6)]
            self._set_values({"pole_set": _match_preset(mags)})

    def poles(self) -> tuple:
        """The poles of the sliders (1/s): ``p_i = -|p_i|``."""
        return tuple(-float(self.controls[f"p{i}"].value) for i in range(1, 6))

    def T(self):
        """The sampling period (s), ``None`` when the continuous controller is selected."""
        if self.controls["continuous"].value:
            return None
        return float(self.controls["T"].value)

    def _design(self, poles):
        """``(controller, None)`` or ``(None, message)`` for these poles; cached."""

        def compute():
            try:
                return design_position_controller(self.plant, poles), None
            except ValueError as err:
                return None, f"no design: {err}"

        return self._designs.get(poles, compute)

    def _bounds(self, poles, ctl, k_E, T):
        """The continuous and (with ``T``) sampled bounds of ``k_f k_E``; cached."""
        bound = self._bound_memo.get((poles, k_E), lambda: force_gain_bound(ctl, k_E))
        sampled = None
        if T is not None:
            sampled = self._bound_memo.get((poles, k_E, T), lambda: force_gain_bound(ctl, k_E, T=T))
        return bound, sampled

    def _settings(self, cls=_State, poles=None, **extra):
        """A ``cls`` holding the controls' values (``poles`` instead of the sliders' if given)."""
        c = self.controls
        poles = self.poles() if poles is None else poles
        return cls(poles, float(c["k_E"].value), float(c["k_f"].value), self.T(), **extra)

    def _base_state(self, poles=None, *, with_verdict=True, **extra):
        """The explorer's state for the controls' values with the design, bounds and verdict.

        Without a design, ``error`` says why and the rest stays ``None``; ``with_verdict=False``
        leaves the verdict to the caller.
        """
        st = self._settings(self._state_type, poles, **extra)
        st.ctl, st.error = self._design(st.poles)
        if st.error is None:
            st.bound, st.bound_sampled = self._bounds(st.poles, st.ctl, st.k_E, st.T)
            if with_verdict:
                st.verdict = stability(st.ctl, st.k_E, st.k_f, T=st.T)
        return st

    def _first_states(self):
        """The state of the initial settings, and the one to build the artists from.

        The second is the first unless it has no design, then it is pole set #1's.
        """
        state = self._compute()
        return state, state if state.error is None else self._compute(tuple(paper.POLE_SETS[1]))

    # -- display -----------------------------------------------------------------------------
    def _controls_box(self):
        c = self.controls
        first = [c[n] for n in ("scenario", "pole_set") if n in c]
        poles = [c[f"p{i}"] for i in range(1, 6)]
        rest = [c[n] for n in ("k_E", "k_f", "T", "continuous", "f_d", "delta") if n in c]
        return widgets.HBox(
            [widgets.VBox([widgets.HBox(first), *poles]), widgets.VBox(rest)],
            layout={"flex_flow": "row wrap"},
        )

    @property
    def widget(self):
        """The container to display: controls, readout and the figure (an ipympl canvas if available)."""
        if self._widget is None:
            canvas = self.figure.canvas
            if isinstance(canvas, widgets.DOMWidget):
                view = canvas
                self._embed_static_image()
            else:  # no ipympl: a static image refreshed on every update
                self._image = widgets.Image(value=self.png(), format="png")
                view = self._image
            self._widget = widgets.VBox([self._controls_box(), self.readout, view])
        return self._widget

    def _repr_mimebundle_(self, **kwargs):
        bundle = self.widget._repr_mimebundle_(**kwargs)
        # What a saved notebook shows (it keeps no widget state), instead of a VBox repr.
        bundle["text/plain"] = (
            f"{type(self).__name__}: live sliders; run this cell in JupyterLab to use them"
        )
        return bundle

    def png(self, dpi=None) -> bytes:
        """The figure as PNG bytes (works without a frontend, e.g. under Agg or nbconvert).

        Parameters
        ----------
        dpi : float, optional
            Resolution (dots per inch); default the figure's.
        """
        buf = io.BytesIO()
        self.figure.savefig(buf, format="png", dpi=dpi or "figure")
        return buf.getvalue()

    def draw(self):
        """Redraw: ``draw_idle`` on an ipympl canvas, else refresh the static image if shown."""
        if self._image is not None:
            self._image.value = self.png()
            return
        self.figure.canvas.draw_idle()
        if self._widget is not None:
            self._embed_static_image()

    def _embed_static_image(self):
        """Without a frontend (nbconvert), keep the ipympl canvas's saved image current.

        ipympl keeps a PNG of the figure in the canvas's ``_data_url`` trait only while no
        frontend has connected (``syncing_data_url``); it is what a notebook saved with its widget
        state shows. ipympl fills it when the canvas is displayed on its own, not when it sits in a
        container, so the explorer does it.
        """
        canvas = self.figure.canvas
        if getattr(canvas, "syncing_data_url", False) and hasattr(canvas, "_data_url"):
            png = base64.b64encode(self.png()).decode("ascii")
            canvas._data_url = f"data:image/png;base64,{png}"

    def close(self):
        """Release the figure (pyplot keeps ipympl figures until closed)."""
        import matplotlib.pyplot as plt

        plt.close(self.figure)

    def update(self, draw: bool = True):
        """Recompute from the current control values, update the artists and the readout.

        This is what the controls' observers call. An ill-conditioned design or a loop that is
        unstable in contact is shown as a verdict, not raised.

        Parameters
        ----------
        draw : bool
            Also redraw the canvas (:meth:`draw`).
        """
        t0 = time.perf_counter()
        self._sync_controls()  # before the render: the figure names the preset the values match
        try:
            self._refresh()
        except (ValueError, ArithmeticError, np.linalg.LinAlgError) as err:
            # The core's way of saying a setting cannot be analysed: a verdict, not a traceback.
            self._show_failure(f"cannot compute this setting: {err}")
        self.last_update_ms = (time.perf_counter() - t0) * 1e3
        if draw:
            self.draw()

    def _compute(self, poles=None) -> _State:
        raise NotImplementedError

    def _refresh(self):
        self.state = self._compute()
        self._render(self.state)

    def _finish(self, state):
        """End of construction: first render, layout computed once and frozen, observers on."""
        for ax in self.axes:  # fewer tick labels: text is most of a draw
            for name in ("x", "y"):
                if getattr(ax, f"get_{name}scale")() == "linear":
                    ax.locator_params(axis=name, nbins=5)
        self.state = state
        self._sync_controls()
        self._render(state)
        self.relayout()
        # ipympl lets the user resize the canvas: lay out again for the new size.
        self.figure.canvas.mpl_connect("resize_event", lambda event: self.relayout())
        for c in self.controls.values():  # the sliders update while dragged (continuous_update)
            c.observe(self._on_change, names="value")

    def relayout(self):
        """Lay the figure out again (constrained layout, once) and freeze it.

        Constrained layout costs about as much as the rest of a draw (it measures every text
        twice); the explorers run it once and keep the axes where it put them, with a verdict
        of a fixed two lines. It runs again when the canvas is resized (ipympl); call it after
        changing the figure's size by hand.
        """
        from matplotlib.layout_engine import ConstrainedLayoutEngine

        engine = ConstrainedLayoutEngine()
        self.figure.set_layout_engine(engine)
        engine.execute(self.figure)
        self.figure.set_layout_engine("none")

    def _say(self, head: str, verdict: str, ok):
        """The figure's verdict: exactly two lines, each cut to the figure's width."""
        width = int(self.figure.get_figwidth() * 72 / (0.6 * self._verdict.get_fontsize()))
        plots.update_verdict(self._verdict, f"{_fit(head, width)}\n{_fit(verdict, width)}", ok=ok)

    def _stale_artists(self):
        """The artists that depend on the design (faded while there is none)."""
        return self.artists

    def _current_g(self) -> float:
        return self._settings().g

    def _readout(self, st: _State, rows):
        """The readout of a state with a design: ``g``, the bounds, the verdict and ``rows``."""
        sampled = st.bound_sampled
        self.readout.value = readout_html(
            st.g,
            st.bound.g_max,
            None if sampled is None else sampled.g_max,
            st.verdict.message,
            ok=st.verdict.stable,
            rows=rows,
        )

    @staticmethod
    def _bound_rows(st: _State):
        rows = [("bound, continuous", st.bound.describe(), "fp-bound")]
        if st.bound_sampled is not None:
            rows.append(
                (f"bound, T = {st.T * 1e3:.4g} ms", st.bound_sampled.describe(), "fp-bound-sampled")
            )
        return rows

    def _show_failure(self, message: str, head: str = "no result for this setting"):
        """Fade the design-dependent artists and show ``message`` as the verdict."""
        plots.set_stale(self._stale_artists(), True)
        self._say(head, message, ok=False)
        self.readout.value = readout_html(self._current_g(), None, None, message, ok=False)

    def _show_internal_error(self, err):
        message = f"internal error ({type(err).__name__}): {err}"
        self.readout.value = readout_html(self._current_g(), None, None, message, ok=False)
        if getattr(self, "_verdict", None) is not None:
            self._say("the explorer could not update", message, ok=False)


# ----------------------------------------------------------------------------- force loop
@dataclass
class _ForceLoopState(_State):
    rl: object = None
    poles_s: np.ndarray | None = field(default=None, repr=False)


class ForceLoopExplorer(Explorer):
    """Root locus of the force loop in ``k_f k_E`` (Figs. 6, 7) with the bounds and a live verdict.

    Three panels: the whole locus, the same locus near the origin (where the slow branches cross
    the imaginary axis and set "max k_f k_E"), and the z-plane poles of the sampled loop with
    the unit circle. The red squares are the closed-loop poles at the current ``k_f k_E``. The
    locus is recomputed only when the design or ``k_E`` changes (or ``k_f k_E`` leaves its
    range); moving ``k_f`` only moves the markers.

    Parameters
    ----------
    pole_set : 1, 2 or sequence of 5 floats
        The report's pole set of ``Gp(s)`` or five negative real poles (1/s).
    k_E : float
        Barrier stiffness (N/m), in :data:`K_E_RANGE`.
    k_f : float
        Force-feedback gain (m/N), in :data:`K_F_RANGE`.
    T : float or None
        Sampling period (s), in :data:`T_RANGE`; ``None`` for the continuous controller.
    plant : Plant
    rel_step : float
        Smoothness of the locus (see :func:`forcepos.root_locus`).
    figsize : (float, float)
        Inches.

    Notes
    -----
    See :class:`Explorer` for the attributes. ``controls``: ``pole_set``, ``p1`` .. ``p5``,
    ``k_E``, ``k_f``, ``T``, ``continuous``. ``state`` holds ``ctl``, ``rl`` (the locus shown),
    ``bound`` (continuous, the tables' "max k_f k_E"), ``bound_sampled``, ``verdict`` and
    ``poles_s`` (the continuous-loop poles at the current ``k_f k_E``).
    """

    _state_type = _ForceLoopState

    def __init__(
        self,
        pole_set=1,
        *,
        k_E: float = 1e5,
        k_f: float = 0.02,
        T: float | None = paper.T,
        plant: Plant = paper.PLANT,
        rel_step: float = 0.03,
        figsize=(9.6, 4.6),
    ):
        super().__init__(plant)
        self._add_pole_controls(pole_set)
        self._add_gain_controls(k_E, k_f, T)
        self.rel_step = check_positive("rel_step", rel_step)
        self._loci = _Memo(32)

        self.figure, axes = plots.new_figure(
            1, 3, figsize=figsize, gridspec_kw={"width_ratios": [1.5, 1.0, 1.0]}
        )
        self.axes = tuple(axes)
        state, seed = self._first_states()
        ax_rl, ax_zoom, ax_z = self.axes
        self.artists = {
            "locus": plots.plot_root_locus(ax_rl, seed.rl, current=seed.poles_s),
            "zoom": plots.plot_root_locus_zoom(ax_zoom, seed.rl, current=seed.poles_s),
            "z": plots.plot_pole_map(
                ax_z,
                {"sampled loop": None, "e^(sT) of the continuous-loop poles": None},
                plane="z",
            ),
        }
        self._verdict = plots.add_verdict(self.figure, "\n")
        self._shown_rl = seed.rl
        self._finish(state)

    def _locus(self, poles, ctl, k_E, g, bound):
        """The locus for display: up to ``root_locus``'s default end, or far enough to cover ``g``.

        The default end is :func:`forcepos.root_locus`'s (1.05 times the bound, or 1e4 when the
        bound is 0 or infinite); a ``g`` beyond it widens the range in octaves, so that a drag
        reuses the wider locus. One ``root_locus`` per range, given the bound already computed.
        """
        hi = 1.05 * bound.g_max if 0 < bound.g_max < math.inf else 1e4
        if g > hi:
            hi = 2.0 ** math.ceil(math.log2(1.1 * g))
        return self._loci.get(
            (poles, k_E, hi),
            lambda: root_locus(ctl, k_E, g_max=hi, bound=bound, rel_step=self.rel_step),
        )

    def _compute(self, poles=None) -> _ForceLoopState:
        st = self._base_state(poles)
        if st.error:
            return st
        st.rl = self._locus(st.poles, st.ctl, st.k_E, st.g, st.bound)
        if st.T is None:
            st.poles_s = st.verdict.poles
        else:
            st.poles_s = force_loop_poles(st.ctl, st.k_E, st.k_f)
        return st

    def _render(self, st: _ForceLoopState):
        a = self.artists
        head = (
            f"k_E = {st.k_E:,.0f} N/m, k_f = {st.k_f:.4g} m/N, k_f k_E = {st.g:.6g}; "
            f"{_t_text(st.T)}"
        )
        if st.error:
            self._show_failure(st.error, head)
            return
        plots.set_stale(self._stale_artists(), False)
        if st.rl is not self._shown_rl:
            plots.update_root_locus(a["locus"], st.rl, current=st.poles_s)
            plots.update_root_locus(a["zoom"], st.rl, current=st.poles_s)
            self._shown_rl = st.rl
        else:
            plots.update_root_locus_marker(a["locus"], st.poles_s)
            plots.update_root_locus_marker(a["zoom"], st.poles_s)
        a["locus"].ax.set_title(f"root locus in k_f k_E, k_E = {st.k_E:,.0f} N/m")
        if st.T is None:
            plots.update_pole_map(a["z"], dict.fromkeys(a["z"].sets))
            a["z"].ax.set_title("continuous: no sampling")
        else:
            zs = st.verdict.poles
            plots.update_pole_map(
                a["z"],
                {
                    "sampled loop": zs,
                    "e^(sT) of the continuous-loop poles": np.exp(st.poles_s * st.T),
                },
            )
            a["z"].ax.set_title(f"sampled loop, T = {st.T * 1e3:.4g} ms")
        bounds = st.bound.describe()
        if st.bound_sampled is not None:
            bounds += " | " + st.bound_sampled.describe()
        self._say(f"{head}: {st.verdict.message}", bounds, ok=st.verdict.stable)
        poles_text = ", ".join(_fmt_pole(p) for p in st.poles_s if p.imag >= 0)
        self._readout(
            st, [*self._bound_rows(st), ("continuous-loop poles (1/s)", poles_text, "fp-poles")]
        )


def _fmt_pole(p) -> str:
    p = complex(p)
    if p.imag == 0:
        return f"{p.real:.4g}"
    return f"{p.real:.4g} ± j{abs(p.imag):.4g}"


# ----------------------------------------------------------------------------- position design
@dataclass
class _DesignState(_State):
    step: tuple | None = None
    go_poles: np.ndarray | None = None
    modes: np.ndarray | None = None


class PositionDesignExplorer(Explorer):
    """Position controller by pole placement (eqs. 7-10): gains, the step of ``Gp(s)`` and what the design means in contact.

    Three panels: the exact unit-step response of ``Gp(s)`` (eq. 10), the designed poles of
    ``Gp`` beside the poles of ``Go(s)`` in contact with a barrier ``k_E`` (eq. 14), and the
    natural frequencies of the plant's two modes against ``k_E``. The readout gives the gains
    ``k1 .. k5`` and, for ``k_E``, ``k_f`` and ``T``, the force-loop bounds and verdict.

    Parameters
    ----------
    pole_set : 1, 2 or sequence of 5 floats
        The report's pole set or five negative real poles (1/s).
    k_E : float
        Barrier stiffness (N/m), in :data:`K_E_RANGE`.
    k_f : float
        Force-feedback gain (m/N), in :data:`K_F_RANGE`.
    T : float or None
        Sampling period (s) or ``None`` (continuous controller).
    plant : Plant
    figsize : (float, float)
        Inches.

    Notes
    -----
    See :class:`Explorer` for the attributes. ``controls``: ``pole_set``, ``p1`` .. ``p5``,
    ``k_E``, ``k_f``, ``T``, ``continuous``. ``state`` holds ``ctl``, ``step`` (``t``, ``y``),
    ``go_poles``, ``bound``, ``bound_sampled``, ``verdict`` and ``modes``.
    """

    _state_type = _DesignState

    def __init__(
        self,
        pole_set=1,
        *,
        k_E: float = 1e5,
        k_f: float = 0.02,
        T: float | None = paper.T,
        plant: Plant = paper.PLANT,
        figsize=(9.6, 4.0),
    ):
        super().__init__(plant)
        self._add_pole_controls(pole_set)
        self._add_gain_controls(k_E, k_f, T)
        self._steps = _Memo(64)
        self._go = _Memo(128)
        mode_k_E = np.geomspace(*K_E_RANGE, 200)

        self.figure, axes = plots.new_figure(1, 3, figsize=figsize)
        self.axes = tuple(axes)
        state, seed = self._first_states()
        ax_step, ax_poles, ax_modes = self.axes
        self.artists = {
            "step": plots.plot_step_response(
                ax_step, *seed.step, title="step of Gp(s), eq. (10); final value 1", legend=False
            ),
            "poles": plots.plot_pole_map(
                ax_poles,
                {"Gp: designed poles": seed.ctl.poles, "Go: poles in contact": seed.go_poles},
                plane="s",
                title="poles of Gp and Go(s), eq. (14)",
            ),
            "modes": plots.plot_mode_frequencies(
                ax_modes,
                mode_k_E,
                plant.natural_frequencies(mode_k_E),
                current=(seed.k_E, seed.modes),
                title="plant modes (undamped)",
            ),
        }
        # What the step and the pole map show: the step depends on the poles only.
        self._shown_step, self._shown_map = seed.poles, (seed.poles, seed.k_E)
        # Minor ticks at 2 and 5 only: a log axis's 32 minor ticks cost 10 ms of every draw.
        ax_modes.xaxis.set_minor_locator(LogLocator(base=10.0, subs=(2.0, 5.0)))
        self._verdict = plots.add_verdict(self.figure, "\n")
        self._finish(state)

    def _stale_artists(self):
        return [self.artists["step"], self.artists["poles"]]  # the plant's modes stay current

    def _compute(self, poles=None) -> _DesignState:
        st = self._base_state(poles)
        st.modes = self.plant.natural_frequencies(st.k_E)  # with or without a design
        if st.error:
            return st
        st.step = self._steps.get(st.poles, lambda: gp_step_response(st.ctl))
        st.go_poles = self._go.get((st.poles, st.k_E), lambda: open_loop_poles(st.ctl, st.k_E))
        return st

    def _render(self, st: _DesignState):
        a = self.artists
        plots.update_mode_marker(a["modes"], st.k_E, st.modes)
        head = f"poles {', '.join(f'{p:.4g}' for p in st.poles)} 1/s"
        if st.error:
            self._show_failure(st.error, head)
            return
        plots.set_stale(self._stale_artists(), False)
        # k_f and T move neither the step nor the poles; k_E moves Go's poles, not the step.
        if self._shown_step != st.poles:
            plots.update_step_response(a["step"], *st.step)
            self._shown_step = st.poles
        if self._shown_map != (st.poles, st.k_E):
            plots.update_pole_map(
                a["poles"],
                {"Gp: designed poles": st.ctl.poles, "Go: poles in contact": st.go_poles},
            )
            self._shown_map = (st.poles, st.k_E)
        gains = ", ".join(
            f"k{i + 1} = {k:.6g} {u}" for i, (k, u) in enumerate(zip(st.ctl.gains, _GAIN_UNITS))
        )
        in_contact = (
            f"in contact, k_E = {st.k_E:,.0f} N/m, k_f = {st.k_f:.4g} m/N, {_t_text(st.T)}: "
            f"{st.verdict.message}"
        )
        self._say(f"{head}: {gains}", in_contact, ok=st.verdict.stable)
        go = ", ".join(_fmt_pole(p) for p in st.go_poles if p.imag >= 0)
        self._readout(
            st,
            [
                ("gains", gains, "fp-gains"),
                ("placement error (relative)", f"{st.ctl.placement_error:.2g}", "fp-placement"),
                (f"poles of Go at k_E = {st.k_E:,.0f} N/m (1/s)", go, "fp-go-poles"),
                *self._bound_rows(st),
            ],
        )


# ----------------------------------------------------------------------------- simulation
@dataclass(kw_only=True)
class _SimState(_State):
    f_d: float
    delta: float
    run: SimulationResult | None = None
    dense: tuple | None = field(default=None, repr=False)


def _scenario_of(scenario) -> paper.Scenario:
    if isinstance(scenario, paper.Scenario):
        return scenario
    if isinstance(scenario, (int, np.integer)) and not isinstance(scenario, bool):
        if int(scenario) in paper.SCENARIOS:
            return paper.SCENARIOS[int(scenario)]
    raise ValueError(
        "scenario must be a forcepos.paper.Scenario or a figure number in "
        f"{sorted(paper.SCENARIOS)}; got {scenario!r}"
    )


class SimulationExplorer(Explorer):
    """Time responses of the combined position/force loop with unilateral contact (Figs. 8-15).

    ``u`` (held between samples), ``x_e`` and ``f_e`` from the exact simulation, between samples
    included, with the barrier and the steady state of eqs. (19)-(24); the verdict of the loop in
    permanent contact and the bounds are in the readout and the figure. ``x_d = x_E + delta``;
    ``x_E``, the start state and the duration come from the scenario (the duration is rounded to
    a whole number of sampling periods).

    Parameters
    ----------
    scenario : forcepos.paper.Scenario or int
        E.g. ``paper.FIG8`` or ``8``; the ``scenario`` control loads the others.
    plant : Plant
    max_points : int
        Most points of the dense output drawn (between 1 and 20 per sample).
    figsize : (float, float)
        Inches.

    Notes
    -----
    See :class:`Explorer` for the attributes. ``controls``: ``scenario`` (a figure number or
    ``"custom"``; choosing one loads its settings), ``pole_set``, ``p1`` .. ``p5``, ``k_E``,
    ``k_f``, ``T``, ``continuous``, ``f_d`` (N) and ``delta`` (m). ``state`` holds ``ctl``,
    ``run`` (the :class:`~forcepos.SimulationResult`), ``dense``, ``bound``, ``bound_sampled``
    and ``verdict`` (of the loop in permanent contact).
    """

    _state_type = _SimState

    def __init__(
        self,
        scenario=paper.FIG8,
        *,
        plant: Plant = paper.PLANT,
        max_points: int = 5000,
        figsize=(9.6, 7.0),
    ):
        super().__init__(plant)
        sc = _scenario_of(scenario)
        if isinstance(max_points, bool) or not isinstance(max_points, (int, np.integer)):
            raise ValueError(f"max_points must be an integer >= 100; got {max_points!r}")
        if max_points < 100:
            raise ValueError(f"max_points must be an integer >= 100; got {max_points!r}")
        self.max_points = int(max_points)
        self.base = sc
        key = next((k for k, v in paper.SCENARIOS.items() if v == sc), "custom")
        self.controls["scenario"] = _dropdown(
            "scenario",
            [(v.figure, k) for k, v in paper.SCENARIOS.items()] + [("custom", "custom")],
            key,
            "load the settings of a section-5 figure",
        )
        self._add_pole_controls(sc.pole_set)
        self._add_gain_controls(sc.k_E, sc.k_f, sc.T)
        self.controls["f_d"] = _linear_slider(
            "f_d", sc.f_d, F_D_RANGE, "N", "desired contact force f_d (N)", step=0.5, fmt=".4g"
        )
        self.controls["delta"] = _linear_slider(
            "delta",
            sc.x_d - sc.x_E,
            DELTA_RANGE,
            "m",
            "position error delta = x_d - x_E (m)",
            step=1e-5,
            fmt=".5f",
        )
        self._runs = _Memo(16)

        self.figure, axes = plots.new_figure(3, 1, figsize=figsize, sharex=True)
        self.axes = tuple(axes)
        state, seed = self._first_states()
        self.artists = plots.plot_time_response(self.axes, seed.run, dense=seed.dense)
        self._verdict = plots.add_verdict(self.figure, "\n")
        self._finish(state)

    def _control_changed(self, name, value):
        if name == "scenario" and value != "custom":
            self.base = paper.SCENARIOS[value]  # x_E, the start state and the duration
        super()._control_changed(name, value)

    def _preset_values(self, name, value) -> dict:
        if name != "scenario" or value == "custom":
            return super()._preset_values(name, value)
        sc = paper.SCENARIOS[value]
        values = super()._preset_values("pole_set", sc.pole_set)
        values.update(
            pole_set=sc.pole_set,
            k_E=sc.k_E,
            k_f=sc.k_f,
            continuous=sc.T is None,
            f_d=sc.f_d,
            delta=sc.x_d - sc.x_E,
        )
        if sc.T is not None:
            values["T"] = sc.T
        return values

    def _sync_presets(self):
        super()._sync_presets()
        c = self.controls
        key = "custom"
        for k, sc in paper.SCENARIOS.items():
            same = (
                c["pole_set"].value == sc.pole_set
                and math.isclose(c["k_E"].value, sc.k_E, rel_tol=1e-9)
                and math.isclose(c["k_f"].value, sc.k_f, rel_tol=1e-9)
                and self.T() == sc.T
                and math.isclose(c["f_d"].value, sc.f_d, rel_tol=1e-9, abs_tol=1e-12)
                and math.isclose(c["delta"].value, sc.x_d - sc.x_E, rel_tol=1e-9, abs_tol=1e-12)
                and sc.x_E == self.base.x_E
                and sc.x0 == self.base.x0
                and sc.t_end == self.base.t_end
            )
            if same:
                key = k
                break
        self._set_values({"scenario": key})

    def t_end(self) -> float:
        """Duration of the runs (s): the scenario's, rounded to a whole number of periods."""
        T = self.T()
        step = 1e-3 if T is None else T
        return max(1, round(self.base.t_end / step)) * step

    def _compute(self, poles=None) -> _SimState:
        c = self.controls
        st = self._base_state(
            poles, with_verdict=False, f_d=float(c["f_d"].value), delta=float(c["delta"].value)
        )
        if st.error:
            return st
        poles, k_E, k_f, T, f_d, delta = st.poles, st.k_E, st.k_f, st.T, st.f_d, st.delta
        base = self.base
        t_end = self.t_end()
        key = (poles, k_E, k_f, T, f_d, delta, base.x_E, base.x0, t_end)

        def run():
            r = simulate(
                st.ctl,
                k_E=k_E,
                k_f=k_f,
                x_E=base.x_E,
                x_d=base.x_E + delta,
                f_d=f_d,
                T=T,
                t_end=t_end,
                x0=base.x0,
            )
            n = len(r.t) - 1
            # The run's verdict is stability() of its loop in permanent contact: kept with it.
            return r, r.dense(max(1, min(20, self.max_points // n))), r.verdict

        st.run, st.dense, st.verdict = self._runs.get(key, run)
        return st

    def _render(self, st: _SimState):
        a = self.artists
        c = self.controls
        label = next((lab for lab, v in c["scenario"].options if v == c["scenario"].value), "")
        head = (
            f"{label}: k_E = {st.k_E:,.0f} N/m, k_f = {st.k_f:.4g} m/N, f_d = {st.f_d:g} N, "
            f"delta = {st.delta * 1e3:.4g} mm, {_t_text(st.T)}"
        )
        if st.error:
            self._show_failure(st.error, head)
            return
        plots.set_stale(self._stale_artists(), False)
        plots.update_time_response(a, st.run, dense=st.dense)
        ok = st.verdict.stable and not st.run.diverged
        self._say(head, f"in permanent contact: {st.verdict.message}; run: {st.run.message}", ok=ok)
        ss = st.run.expected
        where = "on the barrier" if ss.in_contact else "off the barrier"
        self._readout(
            st,
            [
                ("run", st.run.message, "fp-run"),
                (
                    "steady state, eqs. (19)-(24)",
                    f"x_e = {ss.y * 1e3:.6g} mm ({where}), f_e = {ss.f_e:.6g} N, "
                    f"e_y = {ss.e_y * 1e3:.4g} mm, e_f = {ss.e_f:.4g} N",
                    "fp-steady-state",
                ),
                *self._bound_rows(st),
            ],
        )
