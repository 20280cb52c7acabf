"""Benchmark: position design + force-loop bound (target <= 1 ms per design).

Prints medians over repeated runs and ratios against a baseline measured in the same run:
python-control's `place` on the same augmented system (which cannot place repeated poles).

Run: python benchmarks/bench_core.py
"""

import control
from _timing import median_time

import forcepos
from forcepos import paper


def main():
    plant = paper.PLANT
    poles = paper.POLE_SETS[1]
    ctl = forcepos.design_position_controller(plant, poles)
    Az, Bz = plant.A_z(0.0), plant.B_z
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
    ]
    base = None
    print(f"{'operation':45s} {'median':>12s} {'vs baseline':>12s}")
    for name, fn in rows:
        number = 20 if "root_locus" in name else 200
        t = median_time(fn, number=number)
        base = base or t
        print(f"{name:45s} {t * 1e3:9.3f} ms {t / base:11.2f}x")
    t = median_time(
        lambda: forcepos.max_force_gain(forcepos.design_position_controller(plant, poles), 1e5),
        number=200,
    )
    print(
        f"\ndesign + bound: {t * 1e3:.3f} ms median (target <= 1 ms): {'met' if t <= 1e-3 else 'NOT met'}"
    )


if __name__ == "__main__":
    main()
