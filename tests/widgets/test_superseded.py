"""Tests of long updates superseded by the next move: the running Monte Carlo or map stops at its next chunk, and the newest setting is the one shown."""

import matplotlib

matplotlib.use("Agg")

import asyncio  # noqa: E402
import html  # noqa: E402
import re  # noqa: E402
import threading  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from forcepos.montecarlo import monte_carlo  # noqa: E402
from forcepos.study import paper  # noqa: E402
from forcepos.widgets import DigitalExplorer, RobustnessExplorer  # noqa: E402
from forcepos.widgets.robustness import bouncing_text, outcomes_exact  # noqa: E402


def span(ex, css):
    found = re.findall(f'<span class="{css}">([^<]*)</span>', ex.readout.value)
    assert len(found) == 1, (css, ex.readout.value)
    return html.unescape(found[0])


def gate_first_job(ex):
    """Wrap the explorer's progress callback: log ``(job, done, total)`` of every chunk, and
    hold the first job after its first chunk until ``resume`` is set (the browser's next move
    arrives meanwhile)."""
    log, first, held, resume = [], [], threading.Event(), threading.Event()
    original = ex._progress_callback

    def callback(what):
        report = original(what)
        job = ex._local.job

        def wrapped(done, total):
            log.append((job, done, total))
            if not first:
                first.append(job)
            if job is first[0] and not held.is_set():
                held.set()
                assert resume.wait(60), "the second value never came"
            report(done, total)

        return wrapped

    ex._progress_callback = callback
    return log, held, resume


async def move_twice(ex, key, first, second, held, resume):
    """Move ``key`` to ``first``, then, while its update is held after a chunk, to ``second``;
    wait until the explorer is idle."""
    ex.controls[key].value = first
    assert ex.busy  # the observer returned at once: the kernel could read the next move
    while not held.is_set():
        await asyncio.sleep(0.01)
    assert ex.computing and "computing" in ex.readout.value
    ex.controls[key].value = second
    resume.set()
    while ex.busy:
        await asyncio.sleep(0.01)
    await asyncio.sleep(0)


def test_a_new_k_f_stops_the_running_monte_carlo_and_its_runs_are_shown():
    # 200 runs: two chunks of 100 (the explorer's chunks are of at least 100 runs)
    ex = RobustnessExplorer(1, k_f=0.02, n=200, t_end=3.0, seed=3)
    ex.background = True
    log, held, resume = gate_first_job(ex)
    asyncio.run(move_twice(ex, "k_f", 0.01, 0.005, held, resume))

    assert ex.last_error is None
    jobs = list(dict.fromkeys(job for job, _, _ in log))
    assert len(jobs) == 2
    # the first setting stopped after its first chunk of two; the second ran both
    assert [d for j, d, _ in log if j is jobs[0]] == [100]
    assert [d for j, d, _ in log if j is jobs[1]] == [100, 200]
    assert ex.superseded == [("k_f", 100, 200)]
    # what is shown is the second setting's Monte Carlo, called here directly
    mc = monte_carlo(
        paper.controller(1), paper.FIG8, n=200, seed=3, k_f=0.005, k_E=(1e4, 1e7),
        x_E=(0.2 - 1e-3, 0.2 + 1e-3), t_end=3.0, progress=False,
    )  # fmt: skip
    assert ex.state.k_f == 0.005
    np.testing.assert_array_equal(ex.state.result.table["k_E"], mc.table["k_E"])
    np.testing.assert_array_equal(ex.state.result.table["bouncing"], mc.table["bouncing"])
    assert span(ex, "fp-p-bouncing") == bouncing_text(mc.summary, outcomes_exact(mc.table))
    art = ex.artists["stiffness"]
    counts, edges = art.runs.get_data().values, art.runs.get_data().edges
    np.testing.assert_array_equal(counts, np.histogram(mc.table["k_E"], edges)[0])
    assert "0.005 m/N" in ex._verdict.get_text()
    # the marks are gone, and the stopped setting left nothing in the cache
    assert not ex.computing and "computing" not in ex.readout.value
    assert ex.progress.layout.visibility == "hidden"
    assert [key[1] for key in ex._runs] == [0.02, 0.005]
    ex.close()


def test_a_cell_that_sets_a_value_updates_at_once():
    """Outside a browser's message (a cell, a test) the update runs in the observer."""
    ex = RobustnessExplorer(1, k_f=0.02, n=20, t_end=3.0, seed=3)

    async def set_in_a_loop():
        ex.controls["k_f"].value = 0.01  # background "auto": not from the browser
        assert not ex.busy

    asyncio.run(set_in_a_loop())
    assert ex.state.k_f == 0.01 and ex.superseded == []
    ex.close()


def test_a_new_T_stops_the_running_map_rebuild():
    ex = DigitalExplorer()
    ex.background = True
    log, held, resume = gate_first_job(ex)
    T0 = ex.controls["T"].value
    asyncio.run(move_twice(ex, "T", T0 * 1.5, T0 * 2.0, held, resume))
    assert ex.last_error is None
    jobs = list(dict.fromkeys(job for job, _, _ in log))
    first = [d for j, d, _ in log if j is jobs[0]]
    key, done, total = ex.superseded[0]
    # stopped after one of the map's 32 rows; the newest map computed all of them
    assert key == "T" and first == [done] == [1] and total == 32
    assert [d for j, d, _ in log if j is jobs[1]] == list(range(1, 33))
    assert ex.state.T == pytest.approx(T0 * 2.0) and ex.state.error is None
    assert f"T = {T0 * 2.0 * 1e3:.3g} ms" in ex._verdict.get_text()
    assert [k[1] for k in ex._maps._data] == [T0, pytest.approx(T0 * 2.0)]  # no T0 * 1.5 map
    ex.close()
