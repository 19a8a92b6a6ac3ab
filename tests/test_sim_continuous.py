"""The continuous-time loop returns the simulator's Result and fails with a DivergenceError."""

import numpy as np
import pytest

from flexarm.control.dynamic_linearization import DynamicLinearizationLaw
from flexarm.errors import DivergenceError
from flexarm.models.elastic_joint import ElasticJointRobot
from flexarm.models.elastic_joint_complete import CompleteElasticJointRobot, PlanarElasticArmData
from flexarm.models.library import ge_elastic_2link
from flexarm.paths.references import Sinusoid
from flexarm.sim.continuous import simulate_continuous


class EscapesAt(ElasticJointRobot):
    """An elastic 2-link arm with a push on q1 that escapes to infinity at ``t_escape``."""

    t_escape = 0.06

    def dynamics(self, t, x, u, w):
        dx = super().dynamics(t, x, u, w)
        dx[0] += 1e-3 / (self.t_escape - t) ** 2
        return dx


class MotorPD:
    """A continuous PD on the motor angles, with the law interface (no compensator)."""

    n, order, name = 2, 2, "motor_pd"

    class chains:
        size = 0

        @staticmethod
        def derivative(xi, inputs):
            return np.zeros(0)

    def track(self, x, xi, ref_derivs):
        tau = 50.0 * (ref_derivs[0] - x[2:4]) - 5.0 * x[6:8]
        return tau, None, ref_derivs[:2]


def test_result_has_the_standard_signals_and_metrics():
    plant = CompleteElasticJointRobot(PlanarElasticArmData.deluca_2r())
    ref = Sinusoid([0.3, 0.3], 2.0, 0.0, [0.0, 0.5])
    t = np.linspace(0.0, 0.5, 26)
    res = simulate_continuous(plant, DynamicLinearizationLaw(plant), ref,
                              plant.initial_state(q=ref(0.0) + 0.02), t)
    assert res.success and np.array_equal(res["t"], t)
    np.testing.assert_allclose(res["e"], res["ref"] - res["q"], atol=0)
    np.testing.assert_allclose(res["ref"], np.stack([ref(ti) for ti in t]), atol=1e-15)
    assert res["u"].shape == (26, 2) and res["ctrl.xi"].shape[0] == 26
    assert res.metrics["max_abs_e"] == pytest.approx(np.abs(res["e"]).max(axis=0).tolist())


def test_a_failed_integration_is_a_divergence_error_with_the_samples_before():
    base = ge_elastic_2link()
    plant = EscapesAt(base.rigid, base.K, base.J)
    ref = Sinusoid([0.3, 0.3], 2.0, 0.0, [0.0, 0.5])
    t = np.linspace(0.0, 0.2, 21)
    with pytest.raises(DivergenceError, match=r"integration failed on \[0, 0.2\] s") as info:
        simulate_continuous(plant, MotorPD(), ref, plant.initial_state(q=ref(0.0)), t)
    partial = info.value.partial
    assert not partial.success and partial.t.size == 1  # only t = 0: no breakpoint before
