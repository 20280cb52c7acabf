"""The explorers' skeleton: :class:`Explorer` (controls, readout, one figure, cached updates), its state and cache."""

from __future__ import annotations

import asyncio
import base64
import html
import io
import math
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass

import ipywidgets as widgets
import numpy as np

from .. import plots
from .._checks import check_array_finite
from ..analysis import BoundPrecisionError, ForceGainBound, Verdict
from ..analysis.verdict import period_text
from ..controller import N_GAINS, PositionController
from ..design import design_position_controller
from ..options import check_integrator
from ..plant import Plant, check_plant
from ..shortcuts import force_gain_bound, stability
from ..study import paper
from .controls import (
    DELTA_RANGE,
    F_D_RANGE,
    INTEGRATOR_OPTIONS,
    K_E_RANGE,
    K_F_RANGE,
    PAIR_DAMPING_RANGE,
    POLE_RANGE,
    T_RANGE,
    bound_note,
    check_range,
    control_key,
    control_label,
    dropdown,
    linear_slider,
    log_slider,
    loop_text,
    readout_html,
)

__all__ = [
    "Explorer",
    "State",
    "Superseded",
    "Memo",
    "UncertifiedBound",
    "certified_bound",
    "labelled_log_ticks",
    "progress_bar",
    "SLOW_UPDATE_MS",
    "COMPUTING_CSS",
]

#: An update longer than this (ms) is marked as computing while it runs (issue: updates of
#: seconds with no sign of work).
SLOW_UPDATE_MS = 300.0
#: The style of the marks: the figure faded, the readout's old lines greyed.
COMPUTING_CSS = (
    "<style>.fp-computing{opacity:0.35;transition:opacity 0.1s}"
    ".fp-computing-readout{color:#777}"
    ".fp-computing-note{color:#000;background:#fff3c4;padding:0 4px}</style>"
)


def progress_bar():
    """The explorers' progress bar (hidden until a long update starts)."""
    return widgets.IntProgress(
        value=0,
        min=0,
        max=1,
        description="",
        style={"description_width": "8.5em"},
        layout={"width": "480px", "visibility": "hidden"},
    )


class Superseded(Exception):
    """A long update stopped at a chunk because a newer setting arrived (the explorer catches
    it and shows the newer setting instead)."""


@dataclass(eq=False)
class _Job:
    """A long update running in a worker thread: its control, its cancel flag, its progress."""

    key: str
    cancel: threading.Event
    started: float
    thread: threading.Thread | None = None
    done: tuple = (0, 0)


def _change_from_frontend() -> bool:
    """Whether the kernel is handling a message from the browser (a control moved there, a
    ``comm_msg``), not running a cell that set a control's value."""
    try:
        from IPython import get_ipython
    except ImportError:  # pragma: no cover - IPython comes with ipywidgets
        return False
    kernel = getattr(get_ipython(), "kernel", None)
    if kernel is None or not hasattr(kernel, "get_parent"):
        return False
    try:
        parent = kernel.get_parent("shell")
    except TypeError:  # older ipykernel: no channel argument
        parent = kernel.get_parent()
    return (parent or {}).get("header", {}).get("msg_type") == "comm_msg"


_PRESETS = [("set #1", 1), ("set #2", 2), ("custom", "custom")]
#: What a pole_set that is neither a preset's number nor N_GAINS poles in the sliders' range gets.
_BAD_POLE_SET = (
    "pole_set must be 1, 2 or a sequence of {n} real poles p_i with {lo:g} <= -p_i <= {hi:g} 1/s "
    "(the sliders' range); got {value!r}"
)


# ----------------------------------------------------------------------------- small machinery
class Memo:
    """A small least-recently-used cache: ``get(key, compute)``.

    Parameters
    ----------
    size : int
        Most entries kept; the least recently used is dropped beyond it.
    """

    def __init__(self, size: int = 64):
        self._data: OrderedDict = OrderedDict()
        self.size = size

    def __contains__(self, key) -> bool:
        return key in self._data

    def get(self, key, compute):
        """The value cached under ``key``, else ``compute()`` cached under it.

        Parameters
        ----------
        key : hashable
            What the value depends on (e.g. the poles and ``k_E``).
        compute : callable
            Called without arguments on a miss.
        """
        if key in self._data:
            self._data.move_to_end(key)
            return self._data[key]
        value = compute()
        self._data[key] = value
        if len(self._data) > self.size:
            self._data.popitem(last=False)
        return value


@dataclass(frozen=True)
class UncertifiedBound:
    """What a readout shows where the core refuses a bound rounding cannot certify.

    :func:`forcepos.force_gain_bound` raises :class:`~forcepos.BoundPrecisionError` rather than
    give a bound that may be wrong; an explorer's slider can reach such a setting, and shows
    this instead (``g_max`` is ``nan``: the readout's number is ``n/a``).

    Attributes
    ----------
    k_E : float
        Barrier stiffness (N/m).
    T : float or None
        Sampling period (s), ``None`` for the continuous loop.
    reason : str
        The core's message.
    g_max, omega : float
        ``nan``: no bound and no crossing frequency (the readout shows ``n/a``).
    stable_at_zero : bool
        ``True``: nothing is claimed about ``k_f = 0`` (no "unstable at k_f = 0" note).
    intervals : tuple
        Empty: no stable band is claimed.
    """

    k_E: float
    T: float | None
    reason: str
    g_max: float = math.nan
    omega: float = math.nan
    stable_at_zero: bool = True
    intervals: tuple = ()

    def describe(self) -> str:
        """One line for a readout: no bound, and why."""
        where = period_text(self.T)
        return (
            f"max k_f k_E not certified ({where}, k_E = {self.k_E:,.0f} N/m): near the crossing "
            "the loop's eigenvalues move by less than their rounding error at this setting; "
            "the verdict at this k_f stands"
        )


def certified_bound(compute, k_E: float, T):
    """``compute()`` (a :class:`~forcepos.ForceGainBound`), or an :class:`UncertifiedBound`
    where the core cannot certify it.

    Parameters
    ----------
    compute : callable
        Computes the bound, without arguments.
    k_E : float
        Barrier stiffness (N/m), for the message.
    T : float or None
        Sampling period (s), for the message.
    """
    try:
        return compute()
    except BoundPrecisionError as err:
        return UncertifiedBound(k_E, T, str(err))


def labelled_log_ticks(ax, *, x=None, y=None):
    """Labelled ticks at the given multiples of each decade on a log axis (e.g. ``(1, 2, 5)``):
    an axis that spans less than a decade or two still reads (not one labelled tick).

    Parameters
    ----------
    ax : Axes
    x, y : sequence of float, optional
        The multiples for the x and y axes; ``None`` leaves that axis as it is.
    """
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    for axis, subs in ((ax.xaxis, x), (ax.yaxis, y)):
        if subs is None:
            continue
        axis.set_major_locator(LogLocator(base=10.0, subs=subs))
        axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        axis.set_minor_formatter(NullFormatter())


def _check_pole_set(pole_set):
    """``(preset, magnitudes)`` for 1, 2 or five real negative poles."""
    if isinstance(pole_set, (int, np.integer)) and not isinstance(pole_set, bool):
        if pole_set not in paper.POLE_SETS:
            raise ValueError(
                f"pole_set must be 1, 2 or a sequence of {N_GAINS} negative real poles (1/s); got "
                f"{pole_set!r}"
            )
        return int(pole_set), tuple(-p for p in paper.POLE_SETS[pole_set])
    lo, hi = POLE_RANGE
    try:
        poles = check_array_finite("pole_set", pole_set, shape=(N_GAINS,))
    except (TypeError, ValueError):
        raise ValueError(_BAD_POLE_SET.format(n=N_GAINS, lo=lo, hi=hi, value=pole_set)) from None
    if not np.all((-poles >= lo) & (-poles <= hi)):
        raise ValueError(_BAD_POLE_SET.format(n=N_GAINS, lo=lo, hi=hi, value=pole_set))
    mags = tuple(float(-p) for p in poles)
    return _match_preset(mags), mags


def _match_preset(mags) -> int | str:
    for key, preset in paper.POLE_SETS.items():
        if np.allclose(mags, [-p for p in preset], rtol=1e-9, atol=0):
            return key
    return "custom"


def _fit(text: str, width: int) -> str:
    """``text`` cut to ``width`` characters (the figure's line; the readout has it whole)."""
    return text if len(text) <= width else text[: width - 1] + "\u2026"


# ----------------------------------------------------------------------------- the base class
@dataclass
class State:
    """What every explorer's update holds: the settings, the design, the bounds and the verdict.

    Each explorer extends it with what it shows (a locus, a step response, a run).

    Attributes
    ----------
    poles : tuple of float
        The poles of ``Gp(s)`` (1/s).
    k_E : float
        Barrier stiffness (N/m).
    k_f : float
        Force-feedback gain (m/N).
    T : float or None
        Sampling period (s); ``None`` for the continuous-time controller.
    integrator : str
        How the sampled controller forms the integral of eq. (9): ``"forward"`` (SPEC's sum)
        or ``"analog"`` (:data:`forcepos.loop.INTEGRATORS`).
    error : str or None
        Why there is no design for these poles (then the rest is ``None``).
    ctl : PositionController or None
    bound, bound_sampled : ForceGainBound or None
        The continuous bound of ``k_f k_E`` and, with ``T``, the sampled loop's.
    verdict : Verdict or None
        :func:`forcepos.stability` of the loop in contact.
    """

    poles: tuple
    k_E: float
    k_f: float
    T: float | None
    integrator: str = "forward"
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
        By key; each control's ``description`` is what it shows, with its unit
        (:func:`forcepos.widgets.controls.control_label`: ``"|p1| (1/s)"``, ``"k_f (m/N)"``,
        ...). The pole sliders ``p1`` .. ``p5`` hold magnitudes ``|p_i|`` (1/s) of the real
        poles ``p_i = -|p_i|``; ``pole_set`` is ``1``, ``2`` or ``"custom"``; ``k_E`` (N/m),
        ``k_f`` (m/N) and ``T`` (s) are log sliders; ``continuous`` selects the continuous-time
        controller (``T = None``); ``integrator`` how the sampled one integrates
        (``"forward"`` or ``"analog"``).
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

    Parameters
    ----------
    plant : Plant
        The plant the explorer's controllers are designed for.
    """

    #: The class of :attr:`state` (a ``State`` with the explorer's own fields).
    _state_type = State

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
        self._view = None
        #: Whether an update is under way that was marked as computing (:meth:`_mark_computing`).
        self.computing = False
        #: The controls whose last change took longer than :data:`SLOW_UPDATE_MS`.
        self._slow_controls: set = set()
        #: A progress bar for the long updates (07's map, 08's runs), or ``None``.
        self.progress = None
        self._designs = Memo(256)
        self._bound_memo = Memo(128)
        #: Where a long update runs: ``"auto"`` in a worker thread when the change comes from
        #: the browser in a Jupyter kernel (so the kernel reads the next move while it runs, and
        #: the move supersedes it), in the observer otherwise; ``True`` in a worker thread
        #: whenever an asyncio loop runs (tests); ``False`` always in the observer.
        self.background = "auto"
        #: The long updates stopped because a newer setting arrived: ``(key, done, total)``
        #: each, ``done`` of ``total`` items (runs, map rows) computed when it stopped.
        self.superseded: list = []
        #: How many long updates ran in a worker thread (each move of a control that started one).
        self.background_updates = 0
        #: How many moves started an update the explorer knows to be long (a map, a batch of
        #: runs, a bound scan not in the cache: :meth:`_expect_slow`).
        self.long_updates = 0
        self._job = None
        self._local = threading.local()
        self._unmarked_readout = ""

    # -- controls ----------------------------------------------------------------------------
    def _add_pole_controls(self, pole_set):
        """The ``pole_set`` preset and the sliders ``p1`` .. ``p5``; ``pole_set`` is checked."""
        preset, mags = _check_pole_set(pole_set)
        self.controls["pole_set"] = dropdown(
            "pole_set", _PRESETS, preset, "the report's pole sets of Gp(s) (section 5), or custom"
        )
        for i, m in enumerate(mags):
            name = f"p{i + 1}"
            self.controls[name] = log_slider(
                name,
                m,
                POLE_RANGE,
                f"|{name}| (1/s): pole {name} = -|{name}| of Gp(s), eq. (10)",
                anchors=[-paper.POLE_SETS[k][i] for k in paper.POLE_SETS],
                step=0.005,
            )
        # p1 and p2 as a complex pair of natural frequency |p1| and damping zeta (off at first)
        self.controls["pair"] = widgets.Checkbox(
            value=False,
            description=control_label("pair"),
            tooltip="p1, p2 -> -zeta w +- j w sqrt(1 - zeta^2) with w = |p1| (p2 unused)",
            indent=False,
        )
        self.controls["zeta"] = linear_slider(
            "zeta",
            0.7,
            PAIR_DAMPING_RANGE,
            "",
            "damping ratio zeta of the pair",
            step=0.01,
            fmt=".2f",
        )

    def _add_gain_controls(self, k_E, k_f, T, integrator="forward"):
        """The sliders ``k_E``, ``k_f``, ``T``, the ``continuous`` box and the ``integrator``
        choice; the values are checked."""
        k_E = check_range("k_E", k_E, *K_E_RANGE, "N/m")
        k_f = check_range("k_f", k_f, *K_F_RANGE, "m/N")
        if T is not None:
            T = check_range("T", T, *T_RANGE, "s")
        self.controls["k_E"] = log_slider(
            "k_E",
            k_E,
            K_E_RANGE,
            "barrier stiffness k_E (N/m)",
            anchors=paper.K_E_VALUES,
            fmt=",.0f",
        )
        self.controls["k_f"] = log_slider(
            "k_f", k_f, K_F_RANGE, "force-feedback gain k_f (m/N)", anchors=paper.K_F_VALUES
        )
        self.controls["T"] = log_slider(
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
        self.controls["integrator"] = dropdown(
            "integrator",
            INTEGRATOR_OPTIONS,
            check_integrator(integrator),
            "how the sampled controller forms the integral of eq. (9): SPEC's forward sum "
            "q += T (x_i - x_e), or an analog integrator behind the sampler",
        )

    def _add_set_point_controls(self, f_d, delta):
        """The sliders ``f_d`` (N) and ``delta = x_d - x_E`` (``delta`` in m, the slider shows mm).

        Read the position error back in metres with :meth:`delta`.
        """
        self.controls["f_d"] = linear_slider(
            "f_d", f_d, F_D_RANGE, "N", "desired contact force f_d (N)", step=0.5, fmt=".4g"
        )
        self.controls["delta"] = linear_slider(
            "delta",
            round(delta * 1e3, 9),
            tuple(1e3 * d for d in DELTA_RANGE),
            "mm",
            "position error delta = x_d - x_E (mm)",
            step=0.01,
            fmt=".2f",
        )

    def delta(self) -> float:
        """The position error ``delta = x_d - x_E`` (m) of the slider (which shows mm)."""
        return float(self.controls["delta"].value) * 1e-3

    def _on_change(self, change):
        if self._batch:
            return
        key = self._key_of(change["owner"])
        try:
            self._batch += 1
            try:
                self._control_changed(key, change["new"])
            finally:
                self._batch -= 1
            expected = self._expect_slow(key)
            self.long_updates += expected
            slow = expected or key in self._slow_controls
            loop = self._background_loop() if slow or self._job is not None else None
            if loop is not None:
                self._start_job(key, change["new"], loop)
                return
            if slow:
                self._mark_computing(key, change["new"])
            try:
                self.update(draw=self.auto_draw)
            finally:
                self._unmark_computing()
            if self.last_update_ms > SLOW_UPDATE_MS:
                self._slow_controls.add(key)
            else:
                self._slow_controls.discard(key)
        except Exception as err:  # a slider callback must leave the explorer usable
            self.last_error = err
            self._show_internal_error(err)

    # -- long updates: in a worker thread, superseded by the next move ---------------------------
    def _background_loop(self):
        """The event loop to hand a long update's result back to, or ``None`` to run it in the
        observer (:attr:`background`)."""
        if self.background is False:
            return None
        try:
            loop = asyncio.get_running_loop()
        except RuntimeError:
            return None
        return loop if self.background is True or _change_from_frontend() else None

    def _start_job(self, key, value, loop):
        """Compute the controls' setting in a worker thread; a running one is told to stop.

        The kernel's event loop goes on reading the browser's messages meanwhile: the next
        move of a control comes here again, sets the running update's cancel flag (its
        progress callback raises :class:`Superseded` after the chunk under way) and starts the
        newest setting once the stopped one has returned. Only the newest setting's result is
        drawn, on the loop's thread (:meth:`_job_done`); the caches are touched by one thread
        at a time.
        """
        previous = self._job
        if previous is not None:
            previous.cancel.set()
        self._mark_computing(key, value)
        self._sync_controls()
        job = _Job(key, threading.Event(), time.perf_counter())
        self._job = job
        self.background_updates += 1

        def work():
            if previous is not None and previous.thread is not None:
                previous.thread.join()
            self._local.job, self._local.loop = job, loop
            state = error = None
            try:
                if job.cancel.is_set():
                    raise Superseded(key)
                state = self._compute()
            except Superseded:
                pass
            except BaseException as err:  # noqa: BLE001 - shown by _job_done, in the loop
                error = err
            finally:
                self._local.job = None
            loop.call_soon_threadsafe(self._job_done, job, state, error)

        job.thread = threading.Thread(target=work, name="forcepos-explorer-update", daemon=True)
        job.thread.start()

    def _job_done(self, job, state, error):
        """On the loop's thread: show a finished update, unless a newer one has replaced it."""
        if job is not self._job:
            if job.cancel.is_set():
                self.superseded.append((job.key, *job.done))
            return
        self._job = None
        try:
            if isinstance(error, (ValueError, ArithmeticError, np.linalg.LinAlgError)):
                self._show_failure(f"cannot compute this setting: {error}")
            elif error is not None:
                raise error
            else:
                self.state = state
                self._render(state)
            self._progress_done()
            self._relayout_if_wider()
            self.last_update_ms = (time.perf_counter() - job.started) * 1e3
            if self.auto_draw:
                self.draw()
        except Exception as err:  # a slider callback must leave the explorer usable
            self.last_error = err
            self._show_internal_error(err)
        finally:
            self._unmark_computing()
        if self.last_update_ms > SLOW_UPDATE_MS:
            self._slow_controls.add(job.key)
        else:
            self._slow_controls.discard(job.key)

    @property
    def busy(self) -> bool:
        """Whether a long update is running in a worker thread."""
        return self._job is not None

    # -- feedback during long updates ------------------------------------------------------------
    def _expect_slow(self, key) -> bool:
        """Whether the update a change of control ``key`` starts will be long (a map or a
        batch of runs not in the cache); each explorer with long updates says. The base
        explorer also marks a control whose last update took over :data:`SLOW_UPDATE_MS`."""
        return False

    def _mark_computing(self, key, value):
        """At the start of a long update: the readout says what is being computed, with the
        control's new value, and the figure is faded (CSS class ``fp-computing`` on its view:
        the browser shows it at once, before the kernel's work ends)."""
        base = self._unmarked_readout if self.computing else self.readout.value
        self._unmarked_readout = base
        self.computing = True
        control = self.controls.get(key)
        label = control.description if control is not None else key
        shown = f"{value:.4g}" if isinstance(value, float) else str(value)
        note = (
            f'<div class="fp-computing-note"><b>computing…</b> {html.escape(label)} = '
            f"{html.escape(shown)}: the figure and the lines below are the last setting's</div>"
        )
        self.readout.value = note + base
        self.readout.add_class("fp-computing-readout")
        if self._view is not None:
            self._view.add_class("fp-computing")

    def _unmark_computing(self):
        if not self.computing:
            return
        self.computing = False
        self.readout.remove_class("fp-computing-readout")
        if self._view is not None:
            self._view.remove_class("fp-computing")
        self._progress_done()

    def _progress_callback(self, what: str):
        """A ``progress(done, total)`` for the core's long computations that moves
        :attr:`progress` (shown while they run), or ``None`` without a bar.

        In a worker thread (:meth:`_start_job`) it also stops the computation, raising
        :class:`Superseded`, once a newer setting has arrived, and it moves the bar on the
        loop's thread.
        """
        bar = self.progress
        job = getattr(self._local, "job", None)
        loop = getattr(self._local, "loop", None)
        if bar is None and job is None:
            return None

        def show(done, total):
            if bar is not None:
                bar.max = max(1, int(total))
                bar.value = int(done)
                bar.description = what
                bar.layout.visibility = "visible"

        def report(done, total):
            if job is None:
                show(done, total)
                return
            job.done = (int(done), int(total))
            if job.cancel.is_set():
                raise Superseded(f"{what}: stopped after {done} of {total}")
            loop.call_soon_threadsafe(show, done, total)

        report(0, 1)
        return report

    def _progress_done(self):
        if self.progress is not None:
            self.progress.layout.visibility = "hidden"
            self.progress.value = 0

    def _key_of(self, control) -> str:
        """The key of ``control`` in :attr:`controls` (its label's key if it is not there)."""
        for key, c in self.controls.items():
            if c is control:
                return key
        return control_key(control.description)

    def _control_changed(self, name, value):
        """Preset logic before an update: a preset chosen loads its values."""
        self._set_values(self._preset_values(name, value))

    def _preset_values(self, name, value) -> dict:
        """The control values that choosing ``value`` for control ``name`` loads (maybe none)."""
        if name == "pole_set" and value != "custom":
            values = {f"p{i + 1}": -p for i, p in enumerate(paper.POLE_SETS[value])}
            return {**values, "pair": False} if "pair" in self.controls else values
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
        if "pair" in self.controls:
            self.controls["zeta"].disabled = not self.controls["pair"].value
            self.controls["p2"].disabled = bool(self.controls["pair"].value)
        if "integrator" in self.controls:
            self.controls["integrator"].disabled = bool(self.controls["continuous"].value)
        self._sync_presets()

    def _sync_presets(self):
        """Show ``pole_set`` as the preset the pole sliders match, or ``custom``."""
        if "pole_set" in self.controls:
            mags = [self.controls[f"p{i}"].value for i in range(1, N_GAINS + 1)]
            pair = "pair" in self.controls and self.controls["pair"].value
            self._set_values({"pole_set": "custom" if pair else _match_preset(mags)})

    def poles(self) -> tuple:
        """The poles of the sliders (1/s): ``p_i = -|p_i|``; with ``pair`` ticked, ``p1, p2``
        are ``-zeta w +- j w sqrt(1 - zeta^2)`` with ``w = |p1|`` and ``zeta`` the damping."""
        c = self.controls
        poles = [-float(c[f"p{i}"].value) for i in range(1, N_GAINS + 1)]
        if "pair" in c and c["pair"].value:
            w, zeta = float(c["p1"].value), float(c["zeta"].value)
            im = w * math.sqrt(max(0.0, 1.0 - zeta * zeta))
            pair = (complex(-zeta * w, im), complex(-zeta * w, -im)) if im > 0 else (-w, -w)
            poles[:2] = pair
        return tuple(poles)

    def T(self):
        """The sampling period (s), ``None`` when the continuous controller is selected."""
        if self.controls["continuous"].value:
            return None
        return float(self.controls["T"].value)

    def integrator(self) -> str:
        """How the sampled controller integrates (``"forward"`` or ``"analog"``)."""
        control = self.controls.get("integrator")
        return "forward" if control is None else str(control.value)

    def _design(self, poles):
        """``(controller, None)`` or ``(None, message)`` for these poles; cached."""

        def compute():
            try:
                return design_position_controller(self.plant, poles), None
            except ValueError as err:
                return None, f"no design: {err}"

        return self._designs.get(poles, compute)

    def _bounds(self, poles, controller, k_E, T, integrator="forward"):
        """The continuous and (with ``T``) sampled bounds of ``k_f k_E``; cached.

        With ``integrator="analog"`` the sampled bound is a scan (a few tenths of a second,
        :func:`forcepos.force_gain_bound`), computed once per setting.
        """
        bound = self._bound_memo.get(
            (poles, k_E),
            lambda: certified_bound(lambda: force_gain_bound(controller, k_E), k_E, None),
        )
        sampled = None
        if T is not None:
            sampled = self._bound_memo.get(
                (poles, k_E, T, integrator),
                lambda: certified_bound(
                    lambda: force_gain_bound(controller, k_E, T=T, integrator=integrator), k_E, T
                ),
            )
        return bound, sampled

    def _settings(self, cls=State, poles=None, **extra):
        """A ``cls`` holding the controls' values (``poles`` instead of the sliders' if given)."""
        c = self.controls
        poles = self.poles() if poles is None else poles
        T = self.T()
        integrator = "forward" if T is None else self.integrator()
        return cls(
            poles, float(c["k_E"].value), float(c["k_f"].value), T, integrator=integrator, **extra
        )

    def _base_state(self, poles=None, *, with_verdict=True, **extra):
        """The explorer's state for the controls' values with the design, bounds and verdict.

        Without a design, ``error`` says why and the rest stays ``None``; ``with_verdict=False``
        leaves the verdict to the caller.
        """
        st = self._settings(self._state_type, poles, **extra)
        st.ctl, st.error = self._design(st.poles)
        if st.error is None:
            st.bound, st.bound_sampled = self._bounds(st.poles, st.ctl, st.k_E, st.T, st.integrator)
            if with_verdict:
                st.verdict = stability(st.ctl, st.k_E, st.k_f, T=st.T, integrator=st.integrator)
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
        poles = [c[f"p{i}"] for i in range(1, N_GAINS + 1)]
        poles += [c[n] for n in ("pair", "zeta") if n in c]
        rest = [
            c[n]
            for n in ("k_E", "k_f", "T", "continuous", "integrator", "f_d", "delta", "t_end")
            if n in c
        ]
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
            self._view = view
            parts = [self._controls_box(), self.readout, widgets.HTML(COMPUTING_CSS)]
            if self.progress is not None:
                parts.append(self.progress)
            self._widget = widgets.VBox([*parts, view])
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

        if self._job is not None:
            self._job.cancel.set()
            self._job = None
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
        self._progress_done()
        self._relayout_if_wider()
        self.last_update_ms = (time.perf_counter() - t0) * 1e3
        if draw:
            self.draw()

    def _compute(self, poles=None) -> State:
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
        self._progress_done()
        self.relayout()
        # ipympl lets the user resize the canvas: lay out again for the new size.
        self.figure.canvas.mpl_connect("resize_event", lambda event: self.relayout())
        for c in self.controls.values():  # the sliders update while dragged (continuous_update)
            c.observe(self._on_change, names="value")

    def _tick_widths(self) -> tuple:
        """The longest y tick label of each axes (characters): what the frozen layout fits."""
        widths = []
        for ax in self.axes:
            axis = ax.yaxis
            lo, hi = sorted(ax.get_ylim())
            ticks = [t for t in axis.get_majorticklocs() if lo <= t <= hi]
            labels = axis.get_major_formatter().format_ticks(ticks) if ticks else []
            widths.append(max((len(t) for t in labels), default=0))
        return tuple(widths)

    def _relayout_if_wider(self):
        """Lay out again when an axes' y tick labels grew wider than the layout was made for
        (a rescale would clip its axis label, as 06's k_i did)."""
        if self.figure is None or not hasattr(self, "axes"):
            return
        widths = self._tick_widths()
        laid = getattr(self, "_laid_widths", None)
        if laid is not None and any(w > old for w, old in zip(widths, laid)):
            self.relayout()

    def relayout(self):
        """Lay the figure out again (constrained layout, once) and freeze it.

        Constrained layout costs about as much as the rest of a draw (it measures every text
        twice); the explorers run it once and keep the axes where it put them, with a verdict
        of a fixed two lines. It runs again when the canvas is resized (ipympl); call it after
        changing the figure's size by hand.
        """
        from matplotlib.layout_engine import ConstrainedLayoutEngine

        self._free_axis_texts()
        engine = ConstrainedLayoutEngine()
        self.figure.set_layout_engine(engine)
        engine.execute(self.figure)
        self.figure.set_layout_engine("none")
        self._laid_widths = self._tick_widths()
        self._freeze_axis_texts()

    def _freeze_axis_texts(self):
        """Keep the axis labels and titles where matplotlib placed them for this layout.

        At every draw matplotlib places each axis label beside its axis's tick labels and each
        title above its axes, measuring every tick label of the figure to do so: a quarter to a
        third of an explorer's draw. With the layout frozen the explorers place them once, in
        axes coordinates (so a change of resolution, e.g. ipympl's device pixel ratio, keeps
        them in place), and :meth:`relayout` places them again.
        """
        renderer = self.figure.canvas.get_renderer()
        for ax in self.axes:
            ax.get_tightbbox(renderer)  # matplotlib's placement for this layout
            for axis in (ax.xaxis, ax.yaxis):
                label = axis.label
                if label.get_text():
                    shown = label.get_transform().transform(label.get_position())
                    axis.set_label_coords(*ax.transAxes.inverted().transform(shown))
            if hasattr(ax, "_autotitlepos"):
                ax._autotitlepos = False  # the titles stay at the height just computed

    def _free_axis_texts(self):
        """Give the axis labels and titles back to matplotlib's placement (before a layout)."""
        from matplotlib.transforms import IdentityTransform, blended_transform_factory

        for ax in self.axes:
            for axis, blend, xy in (
                (ax.xaxis, (ax.transAxes, IdentityTransform()), (0.5, 0.0)),
                (ax.yaxis, (IdentityTransform(), ax.transAxes), (0.0, 0.5)),
            ):
                if getattr(axis, "_autolabelpos", True) is False:
                    axis.label.set(position=xy, transform=blended_transform_factory(*blend))
                    axis._autolabelpos = True
            if getattr(ax, "_autotitlepos", None) is False:
                ax._autotitlepos = True

    def _tall_left_figure(self, figsize, width_ratios):
        """The figure as one tall panel on the left and two stacked on the right.

        Parameters
        ----------
        figsize : (float, float)
            Inches.
        width_ratios : (float, float)
            Of the left and right columns.

        Returns
        -------
        (Axes, Axes, Axes)
            Left, top right, bottom right.
        """
        self.figure, grid = plots.new_figure(
            2, 2, figsize=figsize, gridspec_kw={"width_ratios": list(width_ratios)}
        )
        gs = grid[0, 0].get_gridspec()
        for ax in grid[:, 0]:
            ax.remove()
        return self.figure.add_subplot(gs[:, 0]), grid[0, 1], grid[1, 1]

    def _figure_legend(self, *axes, ncols: int = 5):
        """One legend below the figure (outside the data) for the labelled artists of ``axes``
        that show something: the axes' own legends go, a curve without points has no entry.

        Called at construction (the layout makes room for it once) and again when which
        artists are empty changes; the entries are rebuilt only then.
        """

        def shows(artist) -> bool:
            if hasattr(artist, "get_xdata"):
                return len(artist.get_xdata()) > 0 and artist.get_visible()
            if hasattr(artist, "get_offsets"):
                return len(artist.get_offsets()) > 0
            return artist.get_visible()

        handles, labels = [], []
        for ax in axes:
            if ax.get_legend() is not None:
                ax.get_legend().remove()
            for h, lab in zip(*ax.get_legend_handles_labels()):
                if not lab.startswith("_") and lab not in labels and shows(h):
                    handles.append(h)
                    labels.append(lab)
        key = tuple(labels)
        old = getattr(self, "_legend", None)
        if old is not None and getattr(self, "_legend_key", None) == key:
            return old
        if old is not None:
            old.remove()
        self._legend = self.figure.legend(  # "outside": a later layout makes room for it
            handles,
            labels,
            loc="outside lower center",
            ncols=min(ncols, max(1, len(labels))),
            fontsize="x-small",
        )
        self._legend_key = key
        return self._legend

    def _say(self, head: str, verdict: str, ok):
        """The figure's verdict: exactly two lines, each cut to the figure's width."""
        width = int(self.figure.get_figwidth() * 72 / (0.6 * self._verdict.get_fontsize()))
        plots.update_verdict(self._verdict, f"{_fit(head, width)}\n{_fit(verdict, width)}", ok=ok)

    def _stale_artists(self):
        """The artists that depend on the design (faded while there is none)."""
        return self.artists

    def _current_g(self) -> float:
        return self._settings().g

    def _readout(self, st: State, rows, *, colour=True):
        """The readout of a state with a design: ``g``, the bounds, the verdict and ``rows``.

        ``colour=False`` shows the verdict in black (a preview, not this explorer's subject).
        """
        sampled = st.bound_sampled
        self.readout.value = readout_html(
            st.g,
            st.bound.g_max,
            None if sampled is None else sampled.g_max,
            st.verdict.message,
            ok=st.verdict.stable if colour else None,
            rows=rows,
            notes=(bound_note(st.bound), bound_note(sampled)),
            subject=self._verdict_subject(st),
        )

    def _verdict_subject(self, st: State) -> str:
        """What the readout's verdict is for: the loop in contact at this ``k_E`` and ``k_f``."""
        return loop_text(st.k_E, st.k_f, st.T, st.integrator)

    @staticmethod
    def _bound_rows(st: State):
        at = f"at k_E = {st.k_E:,.0f} N/m"
        rows = [(f"bound {at}, continuous", st.bound.describe(), "fp-bound")]
        if st.bound_sampled is not None:
            how = "" if st.integrator == "forward" else f", {st.integrator} integrator"
            rows.append(
                (
                    f"bound {at}, T = {st.T * 1e3:.4g} ms{how}",
                    st.bound_sampled.describe(),
                    "fp-bound-sampled",
                )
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
