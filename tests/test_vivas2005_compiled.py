"""The H4 controllers' compiled kernels equal their readable laws, sample by sample.

Each case runs a Vivas & Poignet (2005) scenario through the compiled loop and through the
readable loop (the controller's ``compiled_kernel`` hidden) and compares every signal.
"""

import numpy as np
import pytest

from flexarm.errors import DivergenceError, WorkspaceError
from flexarm.paths.cartesian import CircleReference
from flexarm.paths.references import Sinusoid
from flexarm.scenario import build, load_scenario
from flexarm.sim import simulate


def run(name, overrides, compiled):
    b = build(load_scenario(name, overrides))
    if not compiled:
        b.controller.compiled_kernel = lambda ref: None  # force the readable loop
    sc = b.scenario
    return simulate(b.plant, b.controller, b.reference, sc.simulation.duration_s, b.x0,
                    sensors=b.sensors, actuators=b.actuators, disturbance=b.disturbance,
                    substep_s=sc.simulation.substep_s, delay_steps=sc.simulation.delay_steps,
                    tracked_output=sc.metrics.output)


#: The circle's velocity step moved to t = 0.1 s (short runs that still cross it).
EARLY = {"simulation.duration_s": 0.5, "reference.params.t_start_s": 0.1}

CASES = {
    # circle (velocity step), encoders, differenced velocities, torque limits
    "pid_circle": ("vivas2005/circle_w4:pid", EARLY),
    "ctc_circle": ("vivas2005/circle_w4:ctc", EARLY),
    "pfc_circle": ("vivas2005/circle_w4:pfc_paper", EARLY),
    # a first-degree set-point extrapolation, a one-sample delay
    "pfc_degrees": ("vivas2005/circle_w4:pfc_paper", {
        **EARLY, "simulation.delay_steps": 1,
        "controller.gains.setpoint_degree": 1, "controller.gains.error_degree": 1}),
    # polyline through its corner (t = 1.5 s), then the 4 kg load step (t = 0.6 s)
    "ctc_polyline": ("vivas2005/angle_v024:ctc", {"simulation.duration_s": 1.6,
                                                   "reference.params.t_start_s": 0.0}),
    "pfc_load": ("vivas2005/load_4kg:pfc_paper", {"simulation.duration_s": 0.8}),
    "pid_load": ("vivas2005/load_4kg:pid", {"simulation.duration_s": 0.8}),
    "identification": ("vivas2005/identification", {"simulation.duration_s": 0.3}),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_compiled_kernel_equals_readable_law(case):
    name, overrides = CASES[case]
    fast, slow = (run(name, overrides, compiled) for compiled in (True, False))
    assert fast.meta["compiled_loop"] and not slow.meta["compiled_loop"]
    assert len(fast.t) == len(slow.t)
    for key in slow.signals:
        np.testing.assert_allclose(fast[key], slow[key], rtol=1e-9, atol=1e-9, err_msg=key)
    np.testing.assert_allclose(fast.meta["x_final"], slow.meta["x_final"], rtol=1e-9, atol=1e-9)
    assert np.ptp(slow["u"]) > 0.1  # the case exercises the loop


def test_divergence_at_the_same_sample():
    # one internal model per joint, a degree-2 error extrapolation, a one-sample delay: unstable
    over = {"simulation.duration_s": 0.9, "simulation.delay_steps": 1,
            "controller.gains.setpoint_degree": 1, "controller.gains.error_degree": 2,
            "controller.gains.plant_num": [[2.7], [2.5], [2.9], [2.7]],
            "controller.gains.plant_den": [[1.0, -52.6, 54.7], [1.0, -50.0, 50.0],
                                           [1.0, -52.6, 54.7], [1.0, -55.0, 60.0]]}
    errors = []
    for compiled in (True, False):
        with pytest.raises(DivergenceError) as info:
            run("vivas2005/circle_w4:pfc_paper", over, compiled)
        errors.append(info.value)
    fast, slow = errors
    assert fast.partial.meta["compiled_loop"] and not slow.partial.meta["compiled_loop"]
    assert fast.t == slow.t and 0.0 < fast.t < 0.9
    for key in ("x", "u", "ctrl.u_pfc", "ctrl.w"):
        np.testing.assert_allclose(fast.partial[key], slow.partial[key], rtol=1e-9, atol=1e-9)


def test_unreachable_reference_raises_the_readable_error():
    # the kernel returns NaN torques there; the simulator reruns the readable law, which names
    # the path point (the scenario's own workspace check is bypassed: the reference is swapped)
    b = build(load_scenario("vivas2005/circle_w4:ctc"))
    assert b.controller.compiled_kernel(b.reference) is not None
    far = CircleReference(b.reference.centre, 1.0, 4.0, t_start_s=0.1)
    with pytest.raises(WorkspaceError, match="path point at t = 0 s.*unreachable: leg"):
        simulate(b.plant, b.controller, far, 0.3, b.x0, sensors=b.sensors, substep_s=0.00025)


def test_a_reference_that_is_not_a_pose_runs_the_readable_law():
    # a compiled kernel would read 4 values per row of a 2-dimensional reference
    b = build(load_scenario("vivas2005/circle_w4:pfc_paper"))
    assert b.controller.compiled_kernel(Sinusoid([0.1, 0.1], 1.0)) is None
