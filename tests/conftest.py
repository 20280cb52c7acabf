"""Shared fixtures (the report's controllers, built once per session) and the test markers.

The markers (registered in pyproject.toml, ``--strict-markers``): ``notebooks`` (a notebook's
cells under nbval; added here to every ``.ipynb`` item), ``browser`` (Chromium through
Playwright: every test of ``tests/report/test_browser.py``, ``test_offline_pages.py`` and
``test_long_updates.py``, added here) and ``slow`` (more than a few seconds, marked where the
test is). ``python -m pytest -m "not slow and not browser and not
notebooks"`` is the fast run.
"""

import os
import pickle
from pathlib import Path

import pytest

try:
    import fcntl
except ImportError:  # not POSIX: each worker builds the saved report itself
    fcntl = None

from forcepos.study import paper

# The suite runs in one worker process per core (pytest-xdist, pyproject.toml's addopts): one BLAS
# thread each, so the workers do not oversubscribe the cores. Set here, in the pytest process,
# before the workers start: they inherit it (this process's BLAS is already loaded); a value
# already in the environment is kept.
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

# tests/data holds notebooks the tests execute themselves; nbval must not collect them.
collect_ignore_glob = ["data/*.ipynb"]

#: The study's notebooks.
NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
#: Test modules whose every test drives a browser.
BROWSER_MODULES = {"test_browser.py", "test_offline_pages.py", "test_long_updates.py"}
#: The files that take longest (about 130, 90, 50, 50 and 50 s of one worker on 2 cores), given
#: to the workers first so that no worker starts a long one near the end (pyproject.toml runs
#: the files in this order, ``--no-loadscope-reorder``); the other notebooks and browser
#: modules next, then the rest in collection order.
LONGEST_FIRST = (
    "test_browser.py",
    "07_digital_controller.ipynb",
    "09_findings.ipynb",
    "test_long_updates.py",
    "test_offline_pages.py",
)


def _schedule_rank(item) -> tuple[int, int]:
    name = Path(str(item.path)).name
    if name in LONGEST_FIRST:
        return (0, LONGEST_FIRST.index(name))
    if name.endswith(".ipynb") or name in BROWSER_MODULES:
        return (1, 0)
    return (2, 0)


def pytest_collection_modifyitems(config, items):
    for item in items:
        path = Path(str(item.path))
        if path.suffix == ".ipynb":
            item.add_marker(pytest.mark.notebooks)
        elif path.name in BROWSER_MODULES:
            item.add_marker(pytest.mark.browser)
    items.sort(key=_schedule_rank)  # stable: each file's tests keep their order


@pytest.fixture(scope="session")
def saved_report(tmp_path_factory, worker_id):
    """The offline report of the study's notebooks from the outputs saved in them
    (``build_report(executed=True)``: no kernel starts; nbval checks those outputs against a
    fresh run), with the API reference: ``(out, results, printed)``. Built once per test run,
    for the report's API tests and the browser's: by the first worker that needs it, the others
    waiting on a lock file and reading what it wrote (each worker's own on a system without
    ``fcntl``)."""
    if worker_id == "master" or fcntl is None:
        return _build_saved_report(tmp_path_factory.mktemp("saved-report"))
    shared = tmp_path_factory.getbasetemp().parent  # one directory for the run's workers
    built = shared / "saved-report.pickle"
    with open(shared / "saved-report.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            if not built.exists():
                report = _build_saved_report(shared / "saved-report")
                built.write_bytes(pickle.dumps(report))
            return pickle.loads(built.read_bytes())
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def _build_saved_report(out: Path):
    from forcepos import report

    out.mkdir(parents=True, exist_ok=True)
    lines = []
    results = report.build_report(
        NOTEBOOKS, out, executed=True, progress=lambda *a, **k: lines.append(a[0] if a else "")
    )
    return out, results, "".join(lines)


@pytest.fixture(scope="session", params=[1, 2], ids=["set1", "set2"])
def pole_set(request):
    return request.param


@pytest.fixture(scope="session")
def controllers():
    return {s: paper.controller(s) for s in paper.POLE_SETS}
