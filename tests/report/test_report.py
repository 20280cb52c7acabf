"""The offline HTML report: ``forcepos.report`` (``python -m forcepos report``)."""

import argparse
import base64
import contextlib
import html
import io
import os
import re
import shutil
import sys
from html.parser import HTMLParser
from pathlib import Path

import nbformat
import pytest
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

import forcepos
from forcepos import cli, report
from forcepos.study import paper

FIXTURE = Path(__file__).resolve().parents[1] / "data" / "explorer_fixture.ipynb"
FIXTURE_SUMMARY = (
    "max k_f k_E for pole set #1 at k_E = 100,000 N/m is 2041.34 (paper: 2041, reproduced); "
    "sampled at 10 ms it drops to 1386.12."
)
TAGGED_SUMMARY = "Tagged summary: a plain inline figure and no widgets."


def _notebook(*cells):
    nb = new_notebook(cells=list(cells))
    nb.metadata["kernelspec"] = {
        "name": "python3",
        "display_name": "Python 3",
        "language": "python",
    }
    return nb


def _tagged_notebook():
    summary = new_markdown_cell(f"**Summary:** {TAGGED_SUMMARY}")
    summary.metadata["tags"] = ["summary"]
    return _notebook(
        new_markdown_cell("# An inline figure"),
        summary,
        new_code_cell(
            "%matplotlib inline\n"
            "import matplotlib.pyplot as plt\n"
            "plt.plot([0, 1, 2], [0, 1, 4])\n"
            "plt.show()\n"
            "secret_marker = 'only in the code'"
        ),
    )


def _failing_notebook():
    return _notebook(
        new_markdown_cell("# Fails"),
        new_code_cell("x = 1\nprint('Summary: never complete')"),
        new_code_cell("y = x / 0  # the failing line\nprint(y)"),
        new_code_cell("print('not reached')"),
    )


def _write(directory: Path, name: str, nb) -> Path:
    path = directory / name
    nbformat.write(nb, path)
    return path


def _run(*argv) -> int:
    parser = argparse.ArgumentParser()
    report.add_arguments(parser)
    return report.run(parser.parse_args([str(a) for a in argv]))


@pytest.fixture(scope="module")
def notebooks(tmp_path_factory):
    d = tmp_path_factory.mktemp("notebooks")
    shutil.copy(FIXTURE, d / "01_explorer_fixture.ipynb")
    _write(d, "02_tagged.ipynb", _tagged_notebook())
    (d / "README.ipynb").write_text("not a study notebook: no leading digit")
    return d


@pytest.fixture(scope="module")
def built(notebooks, tmp_path_factory):
    """The report with code hidden, and what it printed: the notebooks executed through the
    report path (the explorer's static snapshot needs a run). The API reference is tested on
    ``saved_report`` (tests/conftest.py), the study's own."""
    out = tmp_path_factory.mktemp("report")
    lines = []
    results = report.build_report(
        notebooks, out, api=False, progress=lambda *a, **k: lines.append(a[0])
    )
    return out, results, "".join(lines)


def _as_saved(nb):
    """``nb`` as ``python -m forcepos execute`` would have saved it, without a kernel: every
    code cell numbered and given a printed line (the tagged notebook's plot a PNG too)."""
    for count, cell in enumerate((c for c in nb.cells if c.cell_type == "code"), 1):
        cell.execution_count = count
        cell.outputs = [nbformat.v4.new_output("stream", name="stdout", text=f"ran {count}\n")]
        if "plt.plot" in cell.source:
            cell.outputs.append(
                nbformat.v4.new_output("display_data", data={"image/png": TINY_PNG})
            )
    return nb


#: A 1 x 1 PNG (base64), as a saved figure.
TINY_PNG = "iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mP8z8BQDwAEhQGAhKmMIQAAAABJRU5ErkJggg=="


@pytest.fixture(scope="module")
def saved_notebooks(tmp_path_factory):
    """The same two notebooks, saved with outputs (written here, not run)."""
    d = tmp_path_factory.mktemp("saved")
    _write(d, "01_explorer_fixture.ipynb", _as_saved(nbformat.read(FIXTURE, as_version=4)))
    _write(d, "02_tagged.ipynb", _as_saved(_tagged_notebook()))
    return d


@pytest.fixture(scope="module")
def built_with_code(saved_notebooks, tmp_path_factory):
    """The report with code shown, of the saved outputs (``executed=True``: no kernel)."""
    out = tmp_path_factory.mktemp("report-code")
    results = report.build_report(
        saved_notebooks, out, with_code=True, executed=True, api=False, progress=None
    )
    assert all(r.ok for r in results), [r.error for r in results]
    return out


def _pages(out: Path):
    return {p.name: p.read_text(encoding="utf-8") for p in out.glob("*.html")}


# ----------------------------------------------------------------------------- offline checks
class _Resources(HTMLParser):
    """Every resource reference of a page: <script src>, <link href>, <img src>, ... and CSS."""

    ATTRS = {
        "script": "src",
        "link": "href",
        "img": "src",
        "iframe": "src",
        "source": "src",
        "video": "src",
        "audio": "src",
        "embed": "src",
        "object": "data",
    }

    def __init__(self):
        super().__init__()
        self.refs, self.css, self.scripts = [], [], 0
        self._in_style = False

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "script":
            self.scripts += 1
        if tag in self.ATTRS and attrs.get(self.ATTRS[tag]) is not None:
            self.refs.append((tag, attrs[self.ATTRS[tag]]))
        if "style" in attrs:
            self.css.append(attrs["style"] or "")
        self._in_style = tag == "style"

    def handle_endtag(self, tag):
        self._in_style = False

    def handle_data(self, data):
        if self._in_style:
            self.css.append(data)


def _resources(page: str) -> _Resources:
    parser = _Resources()
    parser.feed(page)
    return parser


def _css_refs(css: str):
    urls = [m.group(2) for m in re.finditer(r"""url\(\s*(['"]?)(.*?)\1\s*\)""", css)]
    imports = re.findall(r"""@import\s+(?:url\()?\s*['"]?([^'")\s;]+)""", css)
    return urls + imports


def _assert_offline(name: str, page: str):
    res = _resources(page)
    remote = [(t, r) for t, r in res.refs if re.match(r"\s*(https?:)?//", r)]
    assert not remote, f"{name}: network references {remote[:5]}"
    css_remote = [r for css in res.css for r in _css_refs(css) if not r.startswith("data:")]
    assert not css_remote, f"{name}: CSS references {css_remote[:5]}"
    assert not [r for t, r in res.refs if t == "script"], f"{name}: external scripts"
    for cdn in ("cdnjs", "unpkg", "jsdelivr", "require.js", "MathJax.Hub", "embed-amd"):
        assert cdn not in page, f"{name}: mentions {cdn}"
    return res


# ----------------------------------------------------------------------------- the report
@pytest.mark.slow  # the built report: two notebooks run
def test_pages_and_index_exist_with_links_and_summaries(built):
    out, results, _ = built
    pages = _pages(out)
    assert set(pages) == {"index.html", "01_explorer_fixture.html", "02_tagged.html"}
    assert [r.name for r in results] == ["01_explorer_fixture.ipynb", "02_tagged.ipynb"]
    assert all(r.ok for r in results)
    index = pages["index.html"]
    hrefs = re.findall(r'<a href="([^"]+)"', index)
    assert hrefs == ["01_explorer_fixture.html", "02_tagged.html"]
    rows = re.findall(r'<tr class="fp-notebook">(.*?)</tr>', index, re.S)
    assert FIXTURE_SUMMARY in rows[0] and TAGGED_SUMMARY in rows[1]
    assert results[0].summary == FIXTURE_SUMMARY
    # each page links back to the index and repeats its summary
    assert 'href="index.html"' in pages["01_explorer_fixture.html"]
    assert FIXTURE_SUMMARY in pages["01_explorer_fixture.html"]


@pytest.mark.slow  # the built report: two notebooks run
def test_progress_lines(built):
    _, _, printed = built
    assert re.search(r"\[1/2\] 01_explorer_fixture\.ipynb \.\.\. ok \(\d+\.\d s\)", printed)
    assert re.search(r"\[2/2\] 02_tagged\.ipynb \.\.\. ok \(\d+\.\d s\)", printed)


@pytest.mark.slow  # the built report: two notebooks run
def test_pages_load_nothing_from_the_network(built, built_with_code):
    for out in (built[0], built_with_code):
        for name, page in _pages(out).items():
            _assert_offline(name, page)
            assert report.remote_resources(page) == []


@pytest.mark.slow  # the built report: two notebooks run
def test_images_are_data_uris_of_png(built):
    pages = _pages(built[0])
    for name in ("01_explorer_fixture.html", "02_tagged.html"):
        res = _resources(pages[name])
        srcs = [r for t, r in res.refs if t == "img"]
        assert srcs, name
        for src in srcs:
            assert src.startswith("data:image/png;base64,"), (name, src[:60])
            png = base64.b64decode(src.split(",", 1)[1], validate=True)
            assert png[:8] == b"\x89PNG\r\n\x1a\n"
    # the explorer's figure twice (in its VBox and on its own), drawn at the end of the run
    assert (
        len([t for t, _ in _resources(pages["01_explorer_fixture.html"]).refs if t == "img"]) == 2
    )


@pytest.mark.slow  # the built report: two notebooks run
def test_code_hidden_unless_with_code(built, built_with_code):
    hidden, shown = _pages(built[0]), _pages(built_with_code)
    for name in ("01_explorer_fixture.html", "02_tagged.html"):
        assert 'jp-InputArea-editor" data-type' not in hidden[name]
        assert 'jp-InputArea-editor" data-type' in shown[name]
    assert "readout_html" not in hidden["01_explorer_fixture.html"]
    assert "readout_html" in shown["01_explorer_fixture.html"]
    assert "secret_marker" not in hidden["02_tagged.html"]
    assert "secret_marker" in shown["02_tagged.html"]
    # outputs and markdown stay
    assert "Explorer fixture" in hidden["01_explorer_fixture.html"]


@pytest.mark.slow  # the built report: two notebooks run
def test_widgets_are_a_static_snapshot_with_a_note(built):
    page = _pages(built[0])["01_explorer_fixture.html"]
    notes = re.findall(r'<p class="fp-widget-note">(.*?)</p>', page, re.S)
    assert len(notes) == 2
    assert all("sliders" in n and "need JupyterLab" in n for n in notes)
    assert "application/vnd.jupyter.widget" not in page  # no widget state or views left
    # the readout as the kernel left it, per the readout contract
    # set #1 at k_E = 1e5 N/m: the report's 2041 (2041.34), 1386.12 sampled at 10 ms (README)
    assert '<span class="fp-g-max">2041.34</span>' in page
    assert '<span class="fp-g-max-sampled">1386.12</span>' in page
    verdict = forcepos.stability(paper.controller(1), 1e5, 0.002, T=0.01).message
    assert verdict.startswith("stable")  # k_f k_E = 200, far below both bounds
    assert f'<span class="fp-verdict">{verdict}</span>' in page
    assert re.search(r'fp-static-label">k_f</span> <b>0.002</b>', page)
    # no widget notes where there are no widgets
    assert 'class="fp-widget-note"' not in _pages(built[0])["02_tagged.html"]


@pytest.mark.slow  # the built report: two notebooks run
def test_math_is_mathml_with_its_tex_kept(built):
    page = _pages(built[0])["01_explorer_fixture.html"]
    assert '<span class="fp-math" data-tex="k_f k_E &lt; g_{\\max}"><math ' in page
    assert (
        '<div class="fp-math fp-math-display" data-tex="e_f = \\frac{f_d}{1 + k_f k_E}."><math '
        in page
    )
    assert "<mfrac>" in page  # the fraction is typeset, not shown as TeX


def test_tex_to_html_numbers_equations_and_falls_back():
    out = report.tex_to_html(r"Y(s) = G_o(s) X_i(s) \tag{13}", display=True)
    assert out.endswith('<span class="fp-eqno">(13)</span></div>') and "<math" in out
    assert "tag" not in out.split('data-tex="')[1].split('">', 1)[1]  # not rendered as text
    bad = report.tex_to_html(r"\frac{1}{", display=False)
    assert bad.startswith('<code class="fp-tex">') or "<math" in bad


# ----------------------------------------------------------------------------- failures
def test_failure_names_notebook_and_cell_and_exits_nonzero(tmp_path, capsys):
    d = tmp_path / "nbs"
    d.mkdir()
    _write(d, "01_tagged.ipynb", _tagged_notebook())
    _write(d, "02_fails.ipynb", _failing_notebook())
    out = tmp_path / "out"
    assert _run("--notebooks", d, "--out", out, "--no-api") == 1
    captured = capsys.readouterr()
    assert re.search(r"\[1/2\] 01_tagged\.ipynb \.\.\. ok", captured.out)
    assert re.search(r"\[2/2\] 02_fails\.ipynb \.\.\. FAILED \(\d+\.\d s\)", captured.out)
    err = captured.err
    assert "02_fails.ipynb" in err
    assert "cell 2" in err
    assert "y = x / 0  # the failing line" in err
    assert "ZeroDivisionError: division by zero" in err
    assert "1 of 2 notebooks failed" in err
    # the index marks it, the page shows the error and the failing cell's code
    index = (out / "index.html").read_text()
    assert "FAILED" in index and "ZeroDivisionError" in index
    page = (out / "02_fails.html").read_text()
    assert "ZeroDivisionError" in page and "y = x / 0" in page
    assert "not reached" not in page


def test_no_notebooks_is_a_usage_error(tmp_path, capsys):
    assert _run("--notebooks", tmp_path, "--out", tmp_path / "out") == 2
    assert "no notebooks" in capsys.readouterr().err
    assert _run("--notebooks", tmp_path / "missing", "--out", tmp_path / "out") == 2
    assert "does not exist" in capsys.readouterr().err


def test_help_is_complete(capsys):
    parser = argparse.ArgumentParser(prog="python -m forcepos report")
    report.add_arguments(parser)
    with pytest.raises(SystemExit) as exc:
        parser.parse_args(["--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    for option in ("--out", "--with-code", "--notebooks", "--timeout", "Summary:", "Exit status"):
        assert option in text
    text = " ".join(text.split())
    assert "--executed" in text and "without executing them" in text


# ----------------------------------------------------------------------------- units
def test_summary_convention():
    nb = _notebook(new_code_cell("x"), new_code_cell("y"))
    assert report.find_summary(nb) is None
    nb.cells[1].outputs = [
        nbformat.v4.new_output("stream", name="stdout", text="a\nSummary: from output \n")
    ]
    tagged = new_markdown_cell("## Summary: from the tagged cell")
    tagged.metadata["tags"] = ["summary"]
    nb.cells.insert(0, tagged)
    assert report.find_summary(nb) == "from output"  # an output line wins
    nb.cells[2].outputs = []
    assert report.find_summary(nb) == "from the tagged cell"
    nb.cells[0].source = "\n*Figs. 8-12* reproduced"
    assert report.find_summary(nb) == "Figs. 8-12 reproduced"
    # an untagged Markdown paragraph starting with "Summary:" beats the tagged cell
    nb.cells.append(
        new_markdown_cell(
            "# Title\n\nText.\n\n**Summary:** $k_f k_E$ = 2041 reproduced;\nthe `10 ms` bound is lower.\n\nMore."
        )
    )
    assert report.find_summary(nb) == "k_f k_E = 2041 reproduced; the 10 ms bound is lower."
    nb.cells[2].outputs = [
        nbformat.v4.new_output(
            "execute_result", data={"text/plain": "'x'", "text/markdown": "Summary: **md**"}
        )
    ]
    assert report.find_summary(nb) == "**md**"


def test_remote_resources_finds_every_kind():
    page = """<html><head>
    <script src="https://cdn.example/require.js"></script>
    <link rel="stylesheet" href="//fonts.example/css">
    <style>@import url("https://x.example/a.css"); .a { background: url(http://x.example/b.png) }
    .b { background: url(data:image/png;base64,AAAA) }</style></head>
    <body><img src="data:image/png;base64,AAAA"><img src="figure.png">
    <a href="https://example.org/">a link is not a resource</a>
    <div style="background-image: url('https://x.example/c.png')"></div></body></html>"""
    found = report.remote_resources(page)
    assert len(found) == 6, found
    assert any("require.js" in f for f in found) and any("figure.png" in f for f in found)
    assert not any("example.org" in f for f in found)


def test_cell_tags_and_latex_outputs():
    gone = new_markdown_cell("GONE_CELL")
    gone.metadata["tags"] = ["remove-cell"]
    hidden = new_code_cell("HIDDEN_INPUT = 1")
    hidden.metadata["tags"] = ["remove-input"]
    hidden.outputs = [nbformat.v4.new_output("stream", name="stdout", text="VISIBLE_OUT\n")]
    quiet = new_code_cell("x")
    quiet.metadata["tags"] = ["remove-output"]
    quiet.outputs = [nbformat.v4.new_output("stream", name="stdout", text="GONE_OUT\n")]
    latex = new_code_cell("Math(r'\\alpha')")
    latex.outputs = [
        nbformat.v4.new_output(
            "display_data", data={"text/latex": "$\\alpha < 1$", "text/plain": "<Math>"}
        )
    ]
    page = report.export_html(_notebook(gone, hidden, quiet, latex), name="t.ipynb", with_code=True)
    assert "GONE_CELL" not in page and "GONE_OUT" not in page and "HIDDEN_INPUT" not in page
    assert "VISIBLE_OUT" in page
    assert '<pre class="fp-tex">$\\alpha &lt; 1$</pre>' in page
    _assert_offline("t.html", page)


def _input_areas(page: str):
    from bs4 import BeautifulSoup

    soup = BeautifulSoup(page, "html.parser")
    cells = soup.select("div.jp-CodeCell")
    return cells, [c.select_one(".jp-InputArea-editor") for c in cells]


def test_failing_cell_shows_its_code_when_code_is_hidden(tmp_path):
    """Code hidden: the failing cell keeps its input area (nbformat 4.5 or 4.4, no cell ids);
    every other code cell has none and is marked jp-mod-noInput, as with exclude_input."""
    d = tmp_path / "nbs"
    d.mkdir()
    _write(d, "01_fails.ipynb", _failing_notebook())
    old = _failing_notebook()
    old.nbformat_minor = 4
    for cell in old.cells:
        del cell["id"]
    nbformat.write(old, d / "02_fails_v44.ipynb")
    assert "id" not in nbformat.read(d / "02_fails_v44.ipynb", as_version=4).cells[2]
    out = tmp_path / "out"
    results = report.build_report(d, out, api=False, progress=None)
    assert [r.error.cell_index for r in results] == [2, 2]
    for name in ("01_fails.html", "02_fails_v44.html"):
        page = (out / name).read_text()
        cells, inputs = _input_areas(page)
        assert len(cells) == 3, name
        for i in (0, 2):  # before the failure, and never run
            assert inputs[i] is None and "jp-mod-noInput" in cells[i]["class"], (name, i)
        assert inputs[1] is not None, f"{name}: the failing cell's code is not shown"
        assert "y = x / 0  # the failing line" in inputs[1].get_text()
        assert "jp-mod-noInput" not in cells[1]["class"]
        assert "ZeroDivisionError" in cells[1].get_text()


def test_export_html_shows_the_failing_cell_and_leaves_the_notebook_alone():
    shown = new_code_cell("HIDDEN_BUT_FAILED = 1 / 0")
    shown.metadata["tags"] = ["remove-input"]  # the failing cell is shown even so
    shown.outputs = [
        nbformat.v4.new_output("error", ename="ZeroDivisionError", evalue="x", traceback=[])
    ]
    nb = _notebook(new_code_cell("NEVER_SHOWN = 1"), shown)
    before = nbformat.writes(nb)
    error = report.ReportError("t.ipynb", "ZeroDivisionError: x", 1, "HIDDEN_BUT_FAILED = 1 / 0")
    page = report.export_html(nb, name="t.ipynb", error=error)
    _, inputs = _input_areas(page)
    assert inputs[0] is None and "HIDDEN_BUT_FAILED" in inputs[1].get_text()
    assert "NEVER_SHOWN" not in page
    assert nbformat.writes(nb) == before


def test_save_executed_keeps_outputs_and_no_widget_state_or_timestamps(tmp_path):
    nb = _notebook(
        new_code_cell("import ipywidgets as w\nw.IntSlider(3, description='n')"),
        new_code_cell("print('Summary: saved')"),
    )
    nb.metadata["widgets"] = {"stale": True}  # what an earlier run might have left
    nb.cells[1].metadata["execution"] = {"iopub.status.busy": "2000-01-01T00:00:00Z"}
    path = _write(tmp_path, "01_saved.ipynb", nb)
    assert report.save_executed(path) is None
    saved = nbformat.read(path, as_version=4)
    assert "widgets" not in saved.metadata
    assert all("execution" not in c.metadata for c in saved.cells)
    # The view would need the state (and its model id is random): only its text/plain stays.
    assert report.WIDGET_VIEW not in saved.cells[0].outputs[0].data
    assert "IntSlider" in saved.cells[0].outputs[0].data["text/plain"]
    assert saved.cells[1].outputs[0].text == "Summary: saved\n"
    assert [c.execution_count for c in saved.cells] == [1, 2]


# ----------------------------------------------------------------------------- saved outputs
def test_saved_notebook_takes_the_saved_outputs_and_refuses_cells_never_run(tmp_path):
    good = _as_saved(_tagged_notebook())
    skipped = new_code_cell("never_run_on_purpose()")
    skipped.metadata["tags"] = ["skip-execution"]
    good.cells.append(skipped)
    good.cells.append(new_code_cell("   "))  # an empty cell needs no output
    nb, snapshots, error = report.saved_notebook(_write(tmp_path, "01_good.ipynb", good))
    assert error is None and snapshots == {}
    assert nbformat.writes(nb) == nbformat.writes(good)  # as saved, outputs included
    # a code cell with neither an execution count nor outputs: the notebook was saved unrun
    unrun = _as_saved(_tagged_notebook())
    unrun.cells.append(new_code_cell("z = 3  # never run"))
    path = _write(tmp_path, "02_unrun.ipynb", unrun)
    _, _, error = report.saved_notebook(path)
    assert error.notebook == "02_unrun.ipynb" and error.cell_index == 3
    assert error.message.startswith("not executed: this code cell has no saved outputs")
    assert f"python -m forcepos execute {path}" in error.message
    assert "z = 3" in error.describe()


def test_saved_notebook_refuses_a_saved_error_unless_the_cell_expects_it(tmp_path):
    nb = _as_saved(_failing_notebook())
    nb.cells[2].outputs = [
        nbformat.v4.new_output(
            "error", ename="ZeroDivisionError", evalue="division by zero", traceback=[]
        )
    ]
    _, _, error = report.saved_notebook(_write(tmp_path, "01_fails.ipynb", nb))
    assert error.cell_index == 2
    assert error.message == "ZeroDivisionError: division by zero (saved)"
    nb.cells[2].metadata["tags"] = ["raises-exception"]
    assert report.saved_notebook(_write(tmp_path, "02_expected.ipynb", nb))[2] is None
    with pytest.raises(report.NotebookReadError, match="the file is empty"):
        (tmp_path / "03_empty.ipynb").write_text("")
        report.saved_notebook(tmp_path / "03_empty.ipynb")


def test_an_executed_report_shows_the_saved_outputs_and_says_so(built_with_code):
    pages = _pages(built_with_code)
    assert set(pages) == {"index.html", "01_explorer_fixture.html", "02_tagged.html"}
    assert "not executed (python -m forcepos report --executed)" in pages["index.html"]
    assert TAGGED_SUMMARY in pages["index.html"]
    for name in ("01_explorer_fixture.html", "02_tagged.html"):
        assert pages[name].count('class="fp-saved"') == 1, name
        assert "Outputs as saved in the notebook" in pages[name]
        assert "ran 1" in pages[name]  # the saved output, not a run's
    assert f"data:image/png;base64,{TINY_PNG}" in pages["02_tagged.html"]


def test_the_executed_flag_fails_on_a_notebook_saved_unrun_without_a_kernel(tmp_path, capsys):
    d = tmp_path / "nbs"
    d.mkdir()
    marker = tmp_path / "a-notebook-ran"
    _write(d, "01_saved.ipynb", _as_saved(_tagged_notebook()))
    _write(d, "02_unrun.ipynb", _notebook(new_code_cell(f"open({str(marker)!r}, 'w')")))
    out = tmp_path / "out"
    assert _run("--executed", "--no-api", "--notebooks", d, "--out", out) == 1
    captured = capsys.readouterr()
    assert re.search(r"\[1/2\] 01_saved\.ipynb \.\.\. ok", captured.out)
    assert "error: 02_unrun.ipynb: cell 0" in captured.err and "not executed" in captured.err
    assert not marker.exists(), "a notebook ran"
    assert (out / "01_saved.html").is_file() and "FAILED" in (out / "index.html").read_text()


def test_a_dead_kernel_is_reported_with_its_output(tmp_path):
    nb = _notebook(
        new_code_cell("x = 1"),
        new_code_cell(
            "import os, sys\nsys.__stderr__.write('DYING NOW\\n')\nsys.__stderr__.flush()\nos._exit(1)"
        ),
    )
    _, _, error = report.execute_notebook(_write(tmp_path, "01_dies.ipynb", nb), timeout=60)
    assert error is not None and error.cell_index == 1
    assert error.message.startswith("the kernel died\nkernel output:\n")
    assert "DYING NOW" in error.message


def test_timeout_option(capsys):
    parser = report.add_arguments(argparse.ArgumentParser())
    assert parser.parse_args([]).timeout == 600.0
    assert parser.parse_args(["--timeout", "2.5"]).timeout == 2.5
    assert parser.parse_args(["--timeout", "0"]).timeout is None
    for bad, message in [
        ("nan", "must be a finite number > 0 (or 0 for no limit)"),
        ("x", "expected a number of seconds, got 'x'"),
    ]:
        with pytest.raises(SystemExit):
            parser.parse_args(["--timeout", bad])
        assert message in capsys.readouterr().err


def test_a_timeout_need_not_be_an_integer(tmp_path, capsys):
    """nbclient's timeout is an integer trait: 1.5 s is rounded up, and still applies."""
    from forcepos import cli

    d = tmp_path / "nbs"
    d.mkdir()
    _write(d, "01_quick.ipynb", _notebook(new_code_cell("print('Summary: quick')")))
    _write(d, "02_slow.ipynb", _notebook(new_code_cell("import time\ntime.sleep(30)")))
    out = tmp_path / "out"
    status = cli.main(
        ["report", "--notebooks", str(d), "--out", str(out), "--timeout", "1.5", "--no-api"]
    )
    captured = capsys.readouterr()
    assert status == 1, captured.err
    assert "TraitError" not in captured.out + captured.err
    assert re.search(r"01_quick\.ipynb \.\.\. ok", captured.out)
    assert "error: 02_slow.ipynb: cell 0" in captured.err and "timed out" in captured.err


def test_help_says_the_timeout_is_rounded_up(capsys):
    report.add_arguments(argparse.ArgumentParser()).print_help()
    assert "rounded up" in capsys.readouterr().out


# ----------------------------------------------------------------------------- bad input
#: Files named like study notebooks that are not notebooks: (name, content, the reason given).
BROKEN = [
    ("02_truncated.ipynb", '{"cells": [{"cell_type": "code", "sour', "not JSON, or JSON cut short"),
    ("03_empty.ipynb", "", "the file is empty"),
    ("04_list.ipynb", "[1, 2, 3]", "JSON, but not a notebook: a list"),
    ("05_object.ipynb", '{"cells": []}', "JSON, but not a notebook: an object without"),
    ("06_binary.ipynb", b"\x89PNG\r\n\x1a\n\x00\xff", "not UTF-8 text"),
    (
        "07_version.ipynb",
        '{"nbformat": 99, "nbformat_minor": 0}',
        "Unsupported nbformat version 99",
    ),
    (
        "08_invalid.ipynb",
        '{"nbformat": 4, "nbformat_minor": 5, "metadata": {}, "cells": [{"cell_type": "code"}]}',
        "not a valid notebook",
    ),
]


STALE = "STALE INDEX FROM AN EARLIER RUN"


@pytest.fixture(scope="module")
def broken_run(tmp_path_factory):
    """``python -m forcepos report`` on a directory where good and broken notebooks alternate,
    into a directory holding an earlier run's index and a page of a now broken notebook."""
    d = tmp_path_factory.mktemp("broken")
    out = d / "out"
    out.mkdir()
    (out / "index.html").write_text(STALE)
    (out / "02_truncated.html").write_text(STALE)
    for name, content, _ in BROKEN:
        path = d / "nbs" / name
        path.parent.mkdir(exist_ok=True)
        path.write_bytes(content if isinstance(content, bytes) else content.encode())
    # While it runs, each good notebook reads the index as it stands then.
    probe = (
        f"index = open({str(out / 'index.html')!r}).read()\n"
        "print('Summary: during the run the index said',"
        " 'incomplete' if 'This report is incomplete' in index else 'something else')"
    )
    for name in ("01_good.ipynb", "09_good.ipynb"):
        _write(d / "nbs", name, _notebook(new_code_cell(probe)))
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        status = cli.main(["report", "--notebooks", str(d / "nbs"), "--out", str(out), "--no-api"])
    return status, out, stdout.getvalue(), stderr.getvalue()


def _index_rows(out: Path) -> dict[str, tuple[str, str]]:
    """The index's rows by notebook name: (the name's cell, the other cells)."""
    index = (out / "index.html").read_text()
    rows = re.findall(r'<tr class="fp-notebook"><td>(.*?)</td>(.*?)</tr>', index, re.S)
    return {re.sub(r"<[^>]+>", "", name): (name, rest) for name, rest in rows}


def test_broken_notebooks_do_not_stop_the_others(broken_run):
    status, out, stdout, stderr = broken_run
    assert status == 1
    assert "Traceback" not in stdout + stderr
    assert f"{len(BROKEN)} of {len(BROKEN) + 2} notebooks failed" in stderr
    rows = _index_rows(out)
    assert list(rows) == sorted(rows) and len(rows) == len(BROKEN) + 2
    for name in ("01_good", "09_good"):
        link, rest = rows[f"{name}.ipynb"]
        assert f'href="{name}.html"' in link and "fp-status-ok" in rest
        assert "during the run the index said incomplete" in rest
        assert (out / f"{name}.html").is_file()
    index = (out / "index.html").read_text()
    assert STALE not in index and "This report is incomplete" not in index


@pytest.mark.parametrize("name, content, reason", BROKEN, ids=[b[0] for b in BROKEN])
def test_a_broken_notebook_is_named_in_the_index_with_its_reason(broken_run, name, content, reason):
    status, out, stdout, stderr = broken_run
    link, rest = _index_rows(out)[name]
    assert "href" not in link, "a broken notebook has no page to link"
    assert "fp-status-failed" in rest and reason in html.unescape(rest)
    assert re.search(rf"\] {re.escape(name)} \.\.\. FAILED", stdout)
    line = next(x for x in stderr.splitlines() if x.startswith(f"error: {name}: "))
    assert reason in line
    # no page of an earlier run left looking like this run's
    assert not (out / name.replace(".ipynb", ".html")).exists()


def test_read_notebook_names_the_file_and_the_reason(tmp_path):
    for name, content, reason in BROKEN:
        path = tmp_path / name
        path.write_bytes(content if isinstance(content, bytes) else content.encode())
        with pytest.raises(report.NotebookReadError) as exc:
            report.read_notebook(path)
        assert reason in exc.value.reason and str(path) in str(exc.value)
        assert report.save_executed(path).message == f"not run: {exc.value.reason}"
    with pytest.raises(report.NotebookReadError, match="No such file"):
        report.read_notebook(tmp_path / "missing.ipynb")


@pytest.mark.skipif(not Path("/proc/self").exists(), reason="no /proc")
def test_an_unwritable_default_out_is_refused_before_any_notebook_runs(tmp_path, capsys):
    """What argparse cannot check (a default, or the Python API) fails before the first kernel."""
    marker = tmp_path / "a-notebook-ran"
    _write(tmp_path, "01_marks.ipynb", _notebook(new_code_cell(f"open({str(marker)!r}, 'w')")))
    with pytest.raises(OSError, match="cannot write the report into '/proc/forcepos-report'"):
        report.build_report(tmp_path, "/proc/forcepos-report", progress=None)
    args = argparse.Namespace(
        notebooks=tmp_path, out=Path("/proc/forcepos-report"), with_code=False, timeout=60
    )
    assert report.run(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: cannot write the report into")
    assert not marker.exists(), "a notebook ran"


def _read_only_directory(tmp_path: Path) -> Path:
    d = tmp_path / "read-only"
    d.mkdir()
    d.chmod(0o500)
    return d


#: Refused report options: (argv after "report", what the error says). ``{tmp}`` is a temporary
#: directory holding a file ``a-file`` and a read-only directory ``read-only``.
BAD_OPTIONS = [
    (["--out", ""], "--out: expected a directory, got ''"),
    (["--out", "{tmp}/a-file"], "is not a directory"),
    (["--out", "{tmp}/a-file/sub"], "is not a directory"),
    (["--out", "/dev/null"], "'/dev/null' is not a directory"),
    pytest.param(
        ["--out", "/proc/forcepos-report"],
        "cannot create '/proc/forcepos-report'",
        marks=pytest.mark.skipif(not Path("/proc/self").exists(), reason="no /proc"),
    ),
    pytest.param(
        ["--out", "/sys/forcepos-report"],
        "cannot create '/sys/forcepos-report'",
        marks=pytest.mark.skipif(not Path("/sys/kernel").exists(), reason="no /sys"),
    ),
    pytest.param(
        ["--out", "{tmp}/read-only/report"],
        "cannot create",
        marks=pytest.mark.skipif(
            hasattr(os, "geteuid") and os.geteuid() == 0, reason="root may write anywhere"
        ),
    ),
    (["--notebooks", ""], "--notebooks: expected a directory, got ''"),
    (["--notebooks", "{tmp}/a-file"], "is not a directory"),
    (["--timeout", "nan"], "must be a finite number > 0 (or 0 for no limit)"),
    (["--timeout", "10s"], "expected a number of seconds, got '10s'"),
]


@pytest.mark.parametrize("argv, message", BAD_OPTIONS)
def test_bad_options_are_refused_before_any_notebook_runs(
    tmp_path, monkeypatch, capsys, argv, message
):
    marker = tmp_path / "a-notebook-ran"
    nbs = tmp_path / "nbs"
    nbs.mkdir()
    _write(nbs, "01_marks.ipynb", _notebook(new_code_cell(f"open({str(marker)!r}, 'w')")))
    (tmp_path / "a-file").write_text("")
    _read_only_directory(tmp_path)
    monkeypatch.chdir(tmp_path)  # what "" would have meant
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    defaults = {"--notebooks": str(nbs), "--out": str(tmp_path / "out")}
    for option, value in defaults.items():
        if option not in argv:
            argv += [option, value]
    with pytest.raises(SystemExit) as exc:
        cli.main(["report", *argv])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    errors = [line for line in err.splitlines() if "error:" in line]
    assert len(errors) == 1 and message in errors[0], err
    assert "Traceback" not in err
    assert not marker.exists(), "a notebook ran"
    assert not (tmp_path / "out").exists() and not list(tmp_path.glob("*.html"))


def test_the_index_lists_the_findings_page_first(tmp_path):
    from forcepos.report.build import NotebookResult
    from forcepos.report.html import index_html
    from forcepos.report.notebooks import index_order

    names = ["01_model.ipynb", "05_pure_force.ipynb", "09_findings.ipynb", "10_more.ipynb"]
    assert index_order(names) == [2, 0, 1, 3]
    results = [
        NotebookResult(n, tmp_path / n, tmp_path / n.replace(".ipynb", ".html"), f"about {n}", 1.0)
        for n in names
    ]
    page = index_html(results, False, pending=["11_pending.ipynb", "12_findings.ipynb"])
    order = re.findall(r'<tr class="fp-notebook"><td>(?:<a href="[^"]+">)?([^<]+)<', page)
    assert order == [
        "09_findings.ipynb",
        "01_model.ipynb",
        "05_pure_force.ipynb",
        "10_more.ipynb",
        "12_findings.ipynb",
        "11_pending.ipynb",
    ]


# ----------------------------------------------------------------------------- API reference
def _api_pages(out: Path) -> dict[str, str]:
    """The API reference's pages by path below ``out/api/``."""
    api = out / report.API_DIRECTORY
    return {
        p.relative_to(api).as_posix(): p.read_text(encoding="utf-8") for p in api.rglob("*.html")
    }


def _assert_self_contained(name: str, page: str):
    """The resource checks of :func:`_assert_offline`, without its search for CDN names: the API
    pages quote the report's docstrings, which name require.js as what the pages leave out."""
    assert report.remote_resources(page) == [], name
    res = _resources(page)
    assert not [r for t, r in res.refs if not r.startswith(("data:", "#"))], (name, res.refs[:5])
    assert res.scripts == 0, f"{name}: {res.scripts} scripts"
    assert not [r for css in res.css for r in _css_refs(css) if not r.startswith("data:")], name


@pytest.mark.slow  # the study's report, the API reference written
def test_api_reference_is_written_and_linked_from_the_index(saved_report):
    out, results, printed = saved_report
    assert results.api is not None and results.api.ok, results.api.error
    assert re.search(r"\[api\] API reference \.\.\. ok \(\d+\.\d s, \d+ modules\)", printed)
    index = (out / "index.html").read_text()
    assert '<a class="fp-api" href="api/index.html">API reference</a>' in index
    pages = _api_pages(out)
    modules = report.public_modules()
    assert set(pages) == {"index.html"} | {m.replace(".", "/") + ".html" for m in modules}
    for layer in ("forcepos.loop", "forcepos.study.paper", "forcepos.plots", "forcepos.widgets"):
        assert layer in modules
    assert "forcepos.report.api" in modules and "forcepos._checks" not in modules
    api_index = pages["index.html"]
    links = re.findall(r'<a class="fp-module" href="([^"]+)">', api_index)
    assert sorted(links) == sorted(m.replace(".", "/") + ".html" for m in modules)
    assert 'href="../index.html"' in api_index  # back to the report
    # every module page links back to the API index
    assert 'href="../index.html"' in pages["forcepos/loop.html"]
    assert 'href="../../index.html"' in pages["forcepos/study/paper.html"]


@pytest.mark.slow  # the study's report, the API reference written
def test_api_reference_documents_the_loop_and_the_shortcuts(saved_report):
    pages = _api_pages(saved_report[0])
    loop, shortcuts = pages["forcepos/loop.html"], pages["forcepos/shortcuts.html"]
    assert 'id="Loop.gain_bound"' in loop
    assert "The exact stability bound in" in loop
    assert 'id="force_gain_bound"' in shortcuts
    assert 'id="force_gain_bound"' in pages["forcepos.html"]  # re-exported by the package
    # numpy sections are rendered as sections, not as underlined text
    assert "Parameters" in shortcuts and "-------" not in re.sub(
        r"<pre>.*?</pre>", "", shortcuts, flags=re.S
    )


@pytest.mark.slow  # the study's report, the API reference written
def test_api_pages_load_nothing_from_the_network(saved_report):
    for name, page in _api_pages(saved_report[0]).items():
        _assert_self_contained(name, page)
    _assert_offline("index.html", (saved_report[0] / "index.html").read_text())


def _probe_package(directory: Path) -> str:
    """A package of three modules, one of which fails to import."""
    package = directory / "fp_api_probe"
    package.mkdir()
    (package / "__init__.py").write_text('"""A probe package."""\n')
    (package / "good.py").write_text('"""Imports."""\n\n\ndef f(x):\n    """Return ``x``."""\n')
    (package / "broken.py").write_text('raise RuntimeError("broken on purpose")\n')
    return package.name


def test_a_module_that_fails_to_import_is_named_and_the_others_documented(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    name = _probe_package(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    result = report.build_api(out, package=name)
    assert not result.ok and result.modules == ("fp_api_probe", "fp_api_probe.good")
    assert result.failed == {"fp_api_probe.broken": "RuntimeError: broken on purpose"}
    assert result.error.describe() == (
        "API reference: 1 of 3 modules have no page: "
        "fp_api_probe.broken: RuntimeError: broken on purpose"
    )
    pages = _api_pages(out)
    assert set(pages) == {"index.html", "fp_api_probe.html", "fp_api_probe/good.html"}
    assert "no page: RuntimeError: broken on purpose" in pages["index.html"]


def test_an_api_reference_that_cannot_be_built_fails_like_a_notebook(tmp_path, monkeypatch, capsys):
    """pdoc missing: no pages (an earlier run's are removed), one error line, exit status 1,
    and the notebooks still run."""
    monkeypatch.setitem(sys.modules, "pdoc", None)  # import pdoc fails
    d = tmp_path / "nbs"
    d.mkdir()
    _write(d, "01_quick.ipynb", _notebook(new_code_cell("print('Summary: quick')")))
    out = tmp_path / "out"
    (out / "api").mkdir(parents=True)
    (out / "api" / "index.html").write_text(STALE)
    assert _run("--notebooks", d, "--out", out) == 1
    captured = capsys.readouterr()
    assert "Traceback" not in captured.out + captured.err
    assert re.search(r"\[api\] API reference \.\.\. FAILED", captured.out)
    assert re.search(r"\[1/1\] 01_quick\.ipynb \.\.\. ok", captured.out)
    errors = [line for line in captured.err.splitlines() if line.startswith("error: ")]
    assert errors == [
        "error: API reference: not written: ModuleNotFoundError: import of pdoc halted; None in sys.modules"
    ]
    assert "1 notebooks ok, the API reference failed" in captured.err
    assert not (out / "api").exists()
    index = (out / "index.html").read_text()
    assert "API reference: FAILED: not written" in index and 'href="api/' not in index
    assert (out / "01_quick.html").is_file()


def test_no_api_leaves_it_out(tmp_path, capsys):
    d = tmp_path / "nbs"
    d.mkdir()
    _write(d, "01_quick.ipynb", _notebook(new_code_cell("print('Summary: quick')")))
    out = tmp_path / "out"
    assert _run("--notebooks", d, "--out", out, "--no-api") == 0
    captured = capsys.readouterr()
    assert "[api]" not in captured.out and "API" not in (out / "index.html").read_text()
    assert not (out / "api").exists()


def test_help_describes_the_api_reference(capsys):
    report.add_arguments(argparse.ArgumentParser()).print_help()
    text = " ".join(capsys.readouterr().out.split())
    assert "--no-api" in text and "DIR/api/" in text and "pdoc" in text


def test_a_summary_shows_inline_tex_as_text():
    # notebook 04's summary quotes the elastic impact force in TeX; the index shows text
    nb = _notebook(
        new_markdown_cell(
            r"**Summary:** a peak force near $v\sqrt{m_e k_E}$, $\tfrac12 m_e v^2$ of energy, "
            r"$k_E \in [10^4, 10^7]$ N/m, below $\pi/T$, $f_{ss} \approx 0$"
        )
    )
    assert report.find_summary(nb) == (
        "a peak force near v√(m_e k_E), ½ m_e v^2 of energy, k_E ∈ [10^4, 10^7] N/m, below π/T, "
        "f_ss ≈ 0"
    )
    repo = Path(__file__).resolve().parents[2]
    saved = nbformat.read(repo / "notebooks" / "04_combined_simulation.ipynb", as_version=4)
    text = report.find_summary(saved)
    assert "v√(m_e k_E)" in text and "\\" not in text and "$" not in text
