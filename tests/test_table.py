"""Tests of forcepos._table.Table and of the paper's comparison tables built on it."""

from forcepos import Table
from forcepos.study import paper


def test_text_and_html():
    t = Table(["name", "value (N)"], [["a", "1.5"], ["bb", "-20.25"]], title="T")
    text = str(t)
    assert text.splitlines() == [
        "T",
        "name  value (N)",
        "----  ---------",
        "a           1.5",
        "bb       -20.25",
    ]
    assert repr(t) == text
    html = t._repr_html_()
    assert html.startswith("<table><caption>T</caption><thead><tr><th")
    assert '<td style="text-align:right">-20.25</td>' in html


def test_html_is_escaped():
    assert "&lt;b&gt;" in Table(["x"], [["<b>"]])._repr_html_()


def test_comparison_table_shows_paper_computed_difference():
    t = paper.comparison_table(paper.compare_gains(1))
    assert t.header == ["quantity", "paper", "computed", "difference", "printed"]
    k3 = t.rows[2]
    # Section 5, pole set #1: k3 printed 1827.1, computed 1827.0977 (two more decimals shown)
    assert k3 == ["pole set #1: k3 (N/m)", "1827.1", "1827.098", "-0.002", "rounded"]
