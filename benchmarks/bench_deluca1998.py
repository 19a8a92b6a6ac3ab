"""Per-evaluation costs of the De Luca 1998 elastic-joint laws (plain script, prints ratios).

Run: ``PYTHONPATH=src python benchmarks/bench_deluca1998.py``
"""

import time

import numpy as np

from flexarm.control.dynamic_linearization import DynamicLinearizationLaw, InversionController
from flexarm.control.static_linearization import StaticLinearizationLaw
from flexarm.models.elastic_joint_complete import CompleteElasticJointRobot, PlanarElasticArmData
from flexarm.paths.references import Sinusoid
from flexarm.sim import simulate


def per_call_us(fn, repeat=2000):
    fn()
    t0 = time.perf_counter()
    for _ in range(repeat):
        fn()
    return 1e6 * (time.perf_counter() - t0) / repeat


def main():
    rng = np.random.default_rng(0)
    print(f"{'arm':4s} {'item':38s} {'us/call':>10s} {'ratio':>8s}")
    for name, data in (("2R", PlanarElasticArmData.deluca_2r()), ("3R", PlanarElasticArmData.deluca_3r())):
        bench_arm(name, data, rng)


def bench_arm(name, data, rng):
    """Print the per-call costs for one arm."""
    plant = CompleteElasticJointRobot(data)
    n = plant.n
    dyn, sta = DynamicLinearizationLaw(plant), StaticLinearizationLaw(plant)
    x = plant.initial_state(q=rng.normal(size=n))
    xi = rng.normal(size=dyn.n_compensator)
    ref = Sinusoid(np.full(n, 0.3), 2.0)
    rd, rs = ref.evaluate(0.3, dyn.order), ref.evaluate(0.3, 4)
    u, w = np.zeros(n), np.zeros(n)
    f, p = plant.compiled_rhs()
    costs = {
        "plant rhs (Python entry)": per_call_us(lambda: plant.dynamics(0.0, x, u, w)),
        "plant rhs (compiled, as the simulator)": per_call_us(lambda: f(x, u, w, p)),
        "link derivatives q..q^(2N+1) (R5, jets)": per_call_us(lambda: dyn.link_derivatives(x, xi)),
        "dynamic law, full evaluation": per_call_us(lambda: dyn.track(x, xi, rd)),
        "static law (S = 0), full evaluation": per_call_us(lambda: sta.track(x, None, rs)),
    }
    base = costs["static law (S = 0), full evaluation"]
    for item, us in costs.items():
        print(f"{name:4s} {item:38s} {us:10.1f} {us / base:8.2f}")
    x0 = plant.initial_state(q=ref(0.0))
    simulate(plant, InversionController(DynamicLinearizationLaw(plant), 1e-3), ref, 0.01, x0)
    # 0.3 s: the 3R sampled loop diverges later (docs/studies/deluca1998.md, claim 4)
    t0 = time.perf_counter()
    res = simulate(plant, InversionController(DynamicLinearizationLaw(plant), 1e-3), ref, 0.3, x0)
    wall = time.perf_counter() - t0
    print(f"{name:4s} {'1 kHz closed loop (dynamic law)':38s} {1e6 * wall / len(res.t):10.1f} "
          f"{'':8s} us per sample; real-time factor {0.3 / wall:.2f}")


if __name__ == "__main__":
    main()
