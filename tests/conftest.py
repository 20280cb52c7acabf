"""Shared fixtures: the report's controllers, built once per session."""

import pytest

from forcepos import paper


@pytest.fixture(scope="session", params=[1, 2], ids=["set1", "set2"])
def pole_set(request):
    return request.param


@pytest.fixture(scope="session")
def controllers():
    return {s: paper.controller(s) for s in paper.POLE_SETS}
