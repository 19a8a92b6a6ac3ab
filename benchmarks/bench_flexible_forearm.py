"""Costs of the FLEXARM flexible forearm (De Luca 1998, Sect. 3) before and after the
compiled loop and the reduced element model (prints ratios).

Run: ``PYTHONPATH=src python benchmarks/bench_flexible_forearm.py [--repeat N]``.

Right-hand side: microseconds per call (in a numba loop) of the arm kernel (reference
coordinates; the hub-coordinate wrapper adds two scalar loops) of the 2-pinned-mode model and of
the finite-element forearm, all nodal coordinates (6 elements, the former truth plant) and
10 elements reduced to 6 modes (the truth plant now), with and without geometric
stiffening. Loops: every ``deluca1998_flexible`` scenario and its finite-element variants,
and the forearm rows of the comparison matrix, through ``run_scenario`` for their full
duration: "before" is the readable loop with the plant's Python right-hand side (the only
path before; for the FE variants also the former plant, 6 elements unreduced at substep
1e-4 s), "readable" the readable loop with the compiled RK4, "compiled" the loop the run
takes by default. Microseconds per control period and real-time factors in process CPU time
and in wall time, compilation excluded (see ``bench_deluca1998.timed_run``).
"""

from __future__ import annotations

import argparse
import os

import numpy as np
from bench_deluca1998 import _rhs_calls, best_us, loop_row, timed_run

from flexarm.models.flexible_forearm import flexarm_beam, flexarm_beam_fe
from flexarm.scenario import list_scenarios

#: The former finite-element truth plant: every nodal coordinate of 6 elements.
FORMER_FE = {"plant.params.n_elements": 6, "plant.params.reduced_modes": 0, "simulation.substep_s": 1e-4}


def kernels(repeat):
    print(f"{'plant':44s} {'states':>6s} {'rhs us':>8s} {'omega_max':>10s}")
    plants = {
        "2 pinned modes (published)": flexarm_beam(),
        "FE 6 elements, all 12 nodal coordinates": flexarm_beam_fe(n_elements=6),
        "FE 10 elements reduced to 6 modes": flexarm_beam_fe(n_elements=10, reduced_modes=6),
        "  the same without stiffening": flexarm_beam_fe(n_elements=10, reduced_modes=6,
                                                         geometric_stiffening=False),
    }
    for label, plant in plants.items():
        f, p = plant.arm.compiled_rhs()  # the hub-coordinate kernel adds two scalar loops to it
        x, u, w = np.full(plant.n_states, 0.01), np.ones(2), np.zeros(2)
        us = best_us(_rhs_calls, (f, x, u, w, p), 5000, repeat)
        print(f"{label:44s} {plant.n_states:6d} {us:8.2f} {plant.fastest_mode_rad_s():10.0f}")


def loops():
    names = [n for n in list_scenarios()
             if (n.startswith("deluca1998_flexible/") and (":" not in n or ":fe_truth" in n))
             or n.startswith("matrix/flexible_forearm")]
    print(f"\n{'scenario':62s} {'loop':9s} {'us/period':>10s} {'RTF cpu':>8s} {'RTF wall':>9s}  "
          "note (wall and CPU time ratios to before)")
    for name in names:
        before = {"simulation.compiled": False, **(FORMER_FE if ":fe_truth" in name else {})}
        runs = [("before", False, before), ("readable", False, {}), ("default", True, {})]
        first = None
        for label, compiled_loop, over in runs:
            used, simulated, cpu, wall, note = timed_run(name, compiled_loop, overrides=over)
            first = first or (wall, cpu)
            ratios = f"x{first[0] / wall:.1f} wall, x{first[1] / cpu:.1f} CPU"
            loop_row(name, "compiled" if used else label, simulated, cpu, wall, f"{ratios} {note}", width=62)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--no-loops", action="store_true", help="right-hand sides only")
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    kernels(args.repeat)
    if not args.no_loops:
        loops()


if __name__ == "__main__":
    main()
