"""Command line: ``python -m forcepos tables`` (and the other commands), each with ``--help``."""

from __future__ import annotations

import argparse
import sys
import textwrap
from decimal import Decimal

from . import report as _report
from ._table import Table
from .envelope import ENVELOPE, check_envelope
from .options import INTEGRATORS
from .shortcuts import force_gain_bound, force_loop_poles, open_loop_poles
from .study import paper

__all__ = ["main", "format_tables", "format_scenarios", "build_parser"]

_HOW = {
    "rounded": "rounded",
    "truncated": "truncated",
    "rounded or truncated": "either",
    "rounded twice": "rounded twice",
    "neither": "NOT REPRODUCED",
}


def _sampling_period(text: str) -> float:
    """An argparse ``type``: a sampling period in seconds inside the validity envelope."""
    value = _report.parse_seconds(text)
    try:
        return check_envelope("T", value)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def _fmt(x: float, printed: paper.Printed, extra: int = 2) -> str:
    """``x`` with ``extra`` more decimals than the printed number."""
    decimals = max(0, printed.decimals + extra)
    return f"{x:.{decimals}f}"


def _pair_text(re, im) -> str:
    return f"{re} ± j{im}" if im is not None else f"{re}"


def _summarize(hows) -> str:
    """One word for a list of printed numbers: rounded, truncated, or the mix."""
    kinds = set(hows)
    extra = " (one value rounded twice)" if "rounded twice" in kinds else ""
    kinds.discard("rounded twice")
    if kinds <= {"rounded", "rounded or truncated"} and "rounded" in kinds:
        return "rounded" + extra
    if kinds <= {"truncated", "rounded or truncated"} and "truncated" in kinds:
        return "truncated" + extra
    if kinds == {"rounded or truncated"}:
        return "either" + extra
    return ", ".join(sorted(_HOW[h] for h in kinds)) + extra


def _pole_rows(printed_poles, computed):
    """Printed and computed pole lists as text, matched pole by pole, and how they were printed.

    The matching is the one of the paper comparisons (:func:`paper.pole_comparisons`): one
    comparison per real pole, two (real, imaginary part) per pair, in the printed order.
    """
    comparisons = iter(paper.pole_comparisons("", printed_poles, computed))
    paper_txt, comp_txt, hows = [], [], []
    for pp in printed_poles:
        paper_txt.append(str(pp))
        re = next(comparisons)
        if pp.im is None:
            comp_txt.append(_fmt(re.computed, pp.re))
            hows.append(re.how)
        else:
            im = next(comparisons)
            comp_txt.append(_pair_text(_fmt(re.computed, pp.re), _fmt(im.computed, pp.im)))
            hows += [re.how, im.how]
    return ", ".join(paper_txt), ", ".join(comp_txt), hows


def _aligned(header, rows, align=None, indent: str = "  ") -> list[str]:
    """The lines of a :class:`Table` (columns left-aligned unless ``align`` says), indented."""
    table = Table(header, rows, align=align or ["left"] * len(header))
    return textwrap.indent(str(table), indent).split("\n")


def format_tables(pole_sets=(1, 2), T=None, integrator="forward") -> str:
    """Both tables of section 5 with the printed values beside the computed ones.

    Parameters
    ----------
    pole_sets : iterable of int
        Which pole sets (1, 2).
    T : float or None
        If given, add a column with the bound of the loop sampled at ``T`` (s).
    integrator : str
        The sampled controller's integrator, with ``T``.
    """
    out = []
    for s in pole_sets:
        ctl = paper.controller(s)
        poles = ", ".join(f"{p:g}" for p in paper.POLE_SETS[s])
        out.append(f"Pole set #{s}: poles of Gp(s) = {poles} (1/s)")
        out.append("")
        names = ["", "k1 (N/m)", "k2 (N s/m)", "k3 (N/m)", "k4 (N s/m)", "k5 (N/(m s))"]
        rows = [
            ["paper", *[g.text for g in paper.GAINS[s]]],
            ["computed", *[_fmt(k, g) for k, g in zip(ctl.gains, paper.GAINS[s])]],
            ["printed", *[_HOW[g.how(k)] for k, g in zip(ctl.gains, paper.GAINS[s])]],
        ]
        out += _aligned(names, rows, align=["left"] + ["right"] * (len(names) - 1))
        out.append("")
        header = ["k_E (N/m)", "", "poles of Go(s) (1/s)", "max k_f k_E"]
        if T is not None:
            header.append(f"sampled T = {T * 1e3:g} ms ({integrator})")
        table = []
        for k_E in paper.K_E_VALUES:
            p_txt, c_txt, hows = _pole_rows(paper.GO_POLES[s, k_E], open_loop_poles(ctl, k_E))
            printed_g = paper.MAX_G[s, k_E]
            bound = force_gain_bound(ctl, k_E)
            sampled = []
            if T is not None:
                sb = force_gain_bound(ctl, k_E, T=T, integrator=integrator)
                sampled = [f"{sb.g_max:.2f}" if sb.stable_at_zero else "0 (Go unstable)"]
            table.append([f"{k_E:,.0f}", "paper", p_txt, printed_g.text, *([""] * len(sampled))])
            table.append(["", "computed", c_txt, _fmt(bound.g_max, printed_g), *sampled])
            table.append(
                [
                    "",
                    "printed",
                    _summarize(hows),
                    _HOW[printed_g.how(bound.g_max)],
                    *([""] * len(sampled)),
                ]
            )
        out += _aligned(header, table)
        out.append("")
    out.append("Closed-loop poles of the force loop (section 5, text)")
    out.append("")
    table = []
    for (s, k_E, k_f), printed in paper.FORCE_LOOP_POLES.items():
        p_txt, c_txt, hows = _pole_rows(printed, force_loop_poles(paper.controller(s), k_E, k_f))
        case = f"set #{s}, k_E = {k_E:,.0f} N/m, k_f = {k_f:g} m/N"
        table += [
            [case, "paper", p_txt],
            ["", "computed", c_txt],
            ["", "printed", _summarize(hows)],
        ]
    out += _aligned(["case", "", "poles (1/s)"], table)
    out.append("")
    comparisons = paper.compare_all()
    bad = [c for c in comparisons if not c.reproduced]
    twice = [c for c in comparisons if c.how == "rounded twice"]
    total = len(comparisons)
    out.append(
        f"{total - len(bad)} of {total} printed numbers reproduced at the printed precision"
        + (f"; not reproduced: {', '.join(c.quantity for c in bad)}" if bad else "")
        + "."
    )
    for c in twice:
        once = Decimal(repr(c.computed)).quantize(Decimal(1).scaleb(-(c.paper.decimals + 1)))
        out.append(
            f"Rounded twice: {c.quantity}: computed {c.computed:.5f} rounds to {once} and then to "
            f"{c.paper.text}, as printed; rounded once it would be {c.paper.rounded(c.computed):g}."
        )
    out.append("'max k_f k_E' is printed truncated (16.81 -> 16, 185.77 -> 185, 79.68 -> 79).")
    out.append("'either': rounding and truncation give the same printed digits.")
    return "\n".join(out)


def format_scenarios() -> str:
    """Figs. 8-15: k_f k_E against the continuous-time and the 10 ms sampled bounds."""
    header = [
        "figure",
        "set",
        "k_E (N/m)",
        "k_f (m/N)",
        "k_f k_E",
        "bound: continuous",
        "sampled 10 ms",
        "10 ms, analog integral",
        "as simulated",
    ]
    rows = []
    results = paper.scenario_stability()
    for r in results:
        sc = r.scenario
        verdict = "stable" if r.stable_sampled else "UNSTABLE"
        if not r.stable_continuous:
            verdict += " (even in continuous time)"
        rows.append(
            [
                sc.figure,
                f"#{sc.pole_set}",
                f"{sc.k_E:,.0f}",
                f"{sc.k_f:g}",
                f"{r.g:g}",
                f"{r.g_max:.6g}",
                f"{r.g_max_sampled:.6g}",
                f"{r.g_max_analog:.6g}",
                verdict,
            ]
        )
    out = _aligned(header, rows, indent="")
    out.append("")
    out += [r.note for r in results if not r.stable_sampled]
    return "\n".join(out)


def _execute(paths) -> int:
    """``python -m forcepos execute``: save executed notebooks; nonzero if one fails."""
    from pathlib import Path

    try:
        paths = paths or _report.require_notebooks(Path("notebooks"))
        for path in paths:  # each is saved in place: refused before any runs if it cannot be
            _report.check_writable(path)
    except (FileNotFoundError, argparse.ArgumentTypeError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    outcomes = _report.each_with_progress(
        paths, lambda path: (None, _report.save_executed(path)), done="saved"
    )
    failed = [error for _, error, _ in outcomes if error is not None]
    for error in failed:
        print(f"error: {error.describe()}", file=sys.stderr)
    return 1 if failed else 0


def build_parser() -> argparse.ArgumentParser:
    """The ``python -m forcepos`` argument parser."""
    parser = argparse.ArgumentParser(
        prog="python -m forcepos",
        description="Combined position/force control of a one-dimensional manipulator: "
        "reproduce the report's tables and figures.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    tables = sub.add_parser(
        "tables",
        help="print both tables of section 5, printed beside computed values",
        description="Print the gains, the poles of Go(s) and max k_f k_E for both pole sets, "
        "each printed value beside the computed one and whether it was printed rounded or "
        "truncated; then the closed-loop poles quoted in section 5.",
    )
    tables.add_argument(
        "--set",
        type=int,
        choices=(1, 2),
        action="append",
        dest="sets",
        help="only this pole set (repeatable); default both",
    )
    tables.add_argument(
        "--T",
        type=_sampling_period,
        default=None,
        metavar="SECONDS",
        help="add the bound of the loop sampled at this period, e.g. 0.01 (within the validity "
        f"envelope, {ENVELOPE['T'].text()})",
    )
    tables.add_argument(
        "--integrator",
        choices=INTEGRATORS,
        default="forward",
        help="the sampled controller's integral of x_i - x_e (with --T)",
    )
    _report.add_arguments(
        sub.add_parser(
            "report",
            help="execute the notebooks and write an offline HTML report (one page each)",
        )
    )
    execute = sub.add_parser(
        "execute",
        help="execute notebooks in place and save their outputs (what nbval compares)",
        description="Run each notebook top to bottom in a fresh kernel and save it with its "
        "outputs, without widget state or execution timestamps. Re-run this whenever the core "
        "changes what the notebooks show; python -m pytest then checks the saved outputs. "
        "A path that is not a readable notebook, or one this process cannot write, is refused "
        "before any notebook runs (exit status 2); a notebook that fails is left unchanged and the others still run (exit "
        "status 1).",
    )
    execute.add_argument(
        "notebooks",
        type=_report.writable_notebook_file,
        nargs="*",
        metavar="NOTEBOOK",
        help="notebooks to execute (default: notebooks/[0-9]*.ipynb)",
    )
    sub.add_parser(
        "scenarios",
        help="print whether each simulated figure (Figs. 8-15) is stable, by each theory",
        description="For the loops of Figs. 8-15: k_f k_E beside the report's continuous-time "
        "bound and the exact bounds of the loop sampled at 10 ms (forward-rectangle integral, "
        "and an analog integrator), and the verdict as simulated.",
    )
    return parser


def main(argv=None) -> int:
    """Run the command line; returns the exit status.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default ``sys.argv[1:]``).
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        if args.command == "tables":
            print(format_tables(tuple(args.sets or (1, 2)), T=args.T, integrator=args.integrator))
            return 0
        if args.command == "scenarios":
            print(format_scenarios())
            return 0
    except ValueError as err:  # e.g. a bound refused as not certifiable: one line, no traceback
        print(f"error: {err}", file=sys.stderr)
        return 1
    if args.command == "report":
        return _report.run(args)
    if args.command == "execute":
        return _execute(args.notebooks)
    parser.error(f"unknown command {args.command!r}")  # pragma: no cover
    return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
