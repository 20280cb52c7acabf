"""Tests of forcepos.study.digital: notebook 07's cases are computed once per process."""

from forcepos.study import digital, paper


def test_a_case_is_one_entry_however_its_arguments_are_written():
    # notebook 07 calls designs() and its tables designs(T): one computation, not two
    first = digital.designs()
    assert digital.designs(paper.T) is first
    assert digital.designs(T=paper.T) is first
    assert digital.designs(0.005) is not first
