"""Tests of forcepos.cli: `python -m forcepos tables` and the help of every command."""

import re
import subprocess
import sys

import pytest

from forcepos import cli


def run(*args):
    """``python -m forcepos ARGS`` in a subprocess, as a user runs it."""
    return subprocess.run(
        [sys.executable, "-m", "forcepos", *args], capture_output=True, text=True, timeout=120
    )


def main(capsys, *args):
    """``cli.main(ARGS)`` in this process (argparse's exit included): status, stdout, stderr."""
    try:
        status = cli.main(list(args))
    except SystemExit as exc:
        status = exc.code
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def test_tables_prints_both_tables_with_paper_beside_computed():
    out = run("tables")
    assert out.returncode == 0, out.stderr
    text = out.stdout
    assert "Pole set #1: poles of Gp(s) = -5, -9, -14, -18, -20 (1/s)" in text
    assert "Pole set #2: poles of Gp(s) = -2, -4, -20, -25, -30 (1/s)" in text
    # Set #1, k_E = 1,000: printed 16 beside computed 16.81, truncated.
    lines = text.splitlines()
    i = next(k for k, line in enumerate(lines) if line.strip().startswith("1,000") and "16" in line)
    assert "-41.4, -10.4 ± j30.9, -1.9 ± j1.25" in lines[i]
    assert "16.81" in lines[i + 1] and "-41.407" in lines[i + 1]
    assert "truncated" in lines[i + 2]
    assert "61 of 61 printed numbers reproduced at the printed precision." in text
    assert "Rounded twice:" in text and "-2.15" in text


def test_tables_with_sampling_period_adds_the_sampled_bound():
    out = cli.format_tables((1,), T=0.01)
    assert "sampled T = 10 ms (forward)" in out
    assert "1386.12" in out  # set #1, k_E = 1e5, sampled at 10 ms
    assert "Pole set #2" not in out


def test_scenarios_command(capsys):
    status, out, err = main(capsys, "scenarios")
    assert status == 0, err
    line = next(x for x in out.splitlines() if x.startswith("Fig. 8 "))
    assert "2041.34" in line and "1386.12" in line and "UNSTABLE" in line
    assert "UNSTABLE (even in continuous time)" in out


@pytest.mark.parametrize("args", [["--help"], ["tables", "--help"], ["scenarios", "--help"]])
def test_help(capsys, args):
    status, out, _ = main(capsys, *args)
    assert status == 0
    assert "usage: python -m forcepos" in out


def test_bad_arguments_exit_nonzero_with_a_message(capsys):
    status, _, err = main(capsys, "tables", "--T", "-1")
    assert status == 2 and "must be a finite number > 0, got '-1'" in err
    status, _, err = main(capsys, "tables", "--set", "3")
    assert status == 2 and "invalid choice" in err
    status, out, _ = main(capsys)
    assert status == 2 and "tables" in out


@pytest.mark.slow
def test_execute_saves_notebooks_and_names_the_failing_one(tmp_path):
    import nbformat
    from nbformat.v4 import new_code_cell, new_notebook

    for name, source in [("01_ok.ipynb", "print('fine')"), ("02_bad.ipynb", "1 / 0")]:
        nb = new_notebook(cells=[new_code_cell(source)])
        nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3"}
        nbformat.write(nb, tmp_path / name)
    out = run("execute", str(tmp_path / "01_ok.ipynb"), str(tmp_path / "02_bad.ipynb"))
    assert out.returncode == 1
    assert re.search(r"\[1/2\] 01_ok\.ipynb \.\.\. saved \(\d+\.\d s\)", out.stdout), out.stdout
    assert re.search(r"\[2/2\] 02_bad\.ipynb \.\.\. FAILED \(\d+\.\d s\)", out.stdout), out.stdout
    assert "error: 02_bad.ipynb: cell 0" in out.stderr
    assert "ZeroDivisionError" in out.stderr
    saved = nbformat.read(tmp_path / "01_ok.ipynb", as_version=4)
    assert saved.cells[0].outputs[0].text == "fine\n"
    assert not nbformat.read(tmp_path / "02_bad.ipynb", as_version=4).cells[0].outputs


#: ``python -m forcepos execute PATH`` on what is not a notebook: (path, content or None for
#: no file, "dir" for a directory, what the error says).
NOT_NOTEBOOKS = [
    ("missing.ipynb", None, "no such file"),
    ("a-directory.ipynb", "dir", "is a directory, not a notebook"),
    ("empty.ipynb", "", "the file is empty"),
    ("truncated.ipynb", '{"cells": [', "not JSON, or JSON cut short"),
    ("list.ipynb", "[]", "JSON, but not a notebook"),
]


@pytest.mark.parametrize("name, content, message", NOT_NOTEBOOKS, ids=[n[0] for n in NOT_NOTEBOOKS])
def test_execute_refuses_what_is_not_a_notebook(tmp_path, capsys, name, content, message):
    path = tmp_path / name
    if content == "dir":
        path.mkdir()
    elif content is not None:
        path.write_text(content)
    import nbformat
    from nbformat.v4 import new_code_cell, new_notebook

    good = tmp_path / "01_good.ipynb"
    nbformat.write(new_notebook(cells=[new_code_cell("print('ran')")]), good)
    before = good.read_text()
    with pytest.raises(SystemExit) as exc:
        cli.main(["execute", str(good), str(path)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    errors = [line for line in err.splitlines() if "error:" in line]
    assert len(errors) == 1 and str(path) in errors[0] and message in errors[0], err
    assert good.read_text() == before, "a notebook ran before the bad path was refused"


def test_execute_on_a_bad_path_prints_no_traceback(tmp_path):
    out = run("execute", str(tmp_path / "missing.ipynb"))  # as a user runs it: the whole stderr
    assert out.returncode == 2
    assert "Traceback" not in out.stderr
    assert (
        out.stderr.strip()
        .splitlines()[-1]
        .endswith(f"no such file: {str(tmp_path / 'missing.ipynb')!r}")
    )


def test_execute_by_default_names_a_broken_notebook_and_runs_no_kernel(
    tmp_path, monkeypatch, capsys
):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["execute"]) == 2
    assert "notebooks directory 'notebooks' does not exist" in capsys.readouterr().err
    (tmp_path / "notebooks").mkdir()
    assert cli.main(["execute"]) == 2
    assert "no notebooks matching '[0-9]*.ipynb' in 'notebooks'" in capsys.readouterr().err
    (tmp_path / "notebooks" / "01_broken.ipynb").write_text('{"cells": [')
    assert cli.main(["execute"]) == 1
    captured = capsys.readouterr()
    assert "[1/1] 01_broken.ipynb ... FAILED" in captured.out
    assert "error: 01_broken.ipynb: not run: not JSON, or JSON cut short" in captured.err
    assert (tmp_path / "notebooks" / "01_broken.ipynb").read_text() == '{"cells": ['
