"""Benchmark: position design + force-loop bound (target <= 1 ms per design).

Prints medians over repeated runs and ratios against a baseline measured in the same run:
python-control's `place` on the same augmented system (which cannot place repeated poles).
The root loci of a 5- and a 9-state loop show that matching branches by an assignment costs
about as much for nine roots as for five (per gain of the grid).

Run: python benchmarks/bench_core.py
"""

import control
import numpy as np
from _timing import median_time, parse_args

import forcepos
from forcepos import parts
from forcepos.study import paper


def main():
    plant = paper.PLANT
    poles = paper.POLE_SETS[1]
    ctl = forcepos.design_position_controller(plant, poles)
    # the report's augmented system of eqs. (7), (8), z5 = integral of x_e: control.place's input
    Az = np.zeros((5, 5))
    Az[:4, :4], Az[4, :4] = plant.A(0.0), plant.C[0]
    Bz = np.vstack([plant.B, [[0.0]]])
    five = forcepos.Loop(ctl, k_E=1e4)
    # integral force action, a force filter, an actuator lag and a driver lag: nine states
    nine = (
        forcepos.Loop(ctl, k_E=1e4, k_i=0.02)
        .with_part(parts.first_order_lag(1e-3, "f_e", "f_m", name="filter"), on="f_e")
        .with_part(parts.first_order_lag(2e-3, "u", "u_a", name="lag", physical=True), on="u")
        .with_part(
            parts.first_order_lag(1e-3, "u_a", "u_b", name="driver", physical=True), on="u_a"
        )
    )
    rows = [
        ("baseline: control.place (Tits-Yang)", lambda: control.place(Az, Bz, poles)),
        ("design_position_controller", lambda: forcepos.design_position_controller(plant, poles)),
        ("max_force_gain (continuous, exact)", lambda: forcepos.max_force_gain(ctl, 1e5)),
        (
            "design + max_force_gain",
            lambda: forcepos.max_force_gain(forcepos.design_position_controller(plant, poles), 1e5),
        ),
        ("max_force_gain (T = 10 ms, exact)", lambda: forcepos.max_force_gain(ctl, 1e5, T=0.01)),
        ("force_loop_poles", lambda: forcepos.force_loop_poles(ctl, 1e5, 0.02)),
        ("root_locus (k_E = 1e5)", lambda: forcepos.root_locus(ctl, 1e5)),
        ("root_locus of a 5-state loop (k_E = 1e4)", lambda: five.root_locus()),
        ("root_locus of a 9-state loop (k_E = 1e4)", lambda: nine.root_locus()),
    ]
    base = None
    print(f"{'operation':45s} {'median':>12s} {'vs baseline':>12s}")
    for name, fn in rows:
        number = 20 if "root_locus" in name else 200
        if "state loop" in name:
            n_roots = (5 if "5-state" in name else 9, len(fn().gains))
        t = median_time(fn, number=number)
        base = base or t
        extra = f"   ({n_roots[0]} roots, {n_roots[1]} gains)" if "state loop" in name else ""
        print(f"{name:45s} {t * 1e3:9.3f} ms {t / base:11.2f}x{extra}")
    t = median_time(
        lambda: forcepos.max_force_gain(forcepos.design_position_controller(plant, poles), 1e5),
        number=200,
    )
    print(
        f"\ndesign + bound: {t * 1e3:.3f} ms median (target <= 1 ms): {'met' if t <= 1e-3 else 'NOT met'}"
    )


if __name__ == "__main__":
    parse_args(__doc__)
    main()
