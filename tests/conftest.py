"""Shared fixtures: the report's controllers, built once per session."""

import pytest

from forcepos.study import paper

# tests/data holds notebooks the tests execute themselves; nbval must not collect them.
collect_ignore_glob = ["data/*.ipynb"]


@pytest.fixture(scope="session", params=[1, 2], ids=["set1", "set2"])
def pole_set(request):
    return request.param


@pytest.fixture(scope="session")
def controllers():
    return {s: paper.controller(s) for s in paper.POLE_SETS}
