"""Closed-loop tip tracking on the FLEXARM: state-trajectory regulator vs joint-level tracking.

Spec deluca1998-flexible-link-tip-tracking.md, tests T6 and T9.
"""

import numpy as np
import pytest

from flexarm.control.rigid_joint_tracking import JointPDTracking
from flexarm.control.stable_inversion import BoundedInverse
from flexarm.control.state_trajectory_regulator import StateTrajectoryRegulator, lqr_gain
from flexarm.errors import ParameterError
from flexarm.models.flexible_forearm import FlexibleForearm, LinearFlexarm
from flexarm.paths.references import PolynomialRestToRest
from flexarm.sim import simulate

T, PRE, POST = 1.0, 0.7, 1.3
DUR = PRE + T + POST
DT = 1e-3


def reference(start=PRE):
    return PolynomialRestToRest([0.0, 0.0], [np.pi / 4, np.pi / 4], T, t0_s=start, rest_order=3)


def tip_error(plant, controller, duration=DUR, x0=None, ref=None):
    ref = ref or reference()
    res = simulate(plant, controller, ref, duration, plant.initial_state() if x0 is None else x0,
                   tracked_output="tip")
    return res, np.abs(res["e"]).max(axis=1)


@pytest.fixture(scope="module")
def beam():
    return FlexibleForearm()


@pytest.fixture(scope="module")
def beam_traj(beam):
    return BoundedInverse(beam).solve(reference(), 0.0, DUR, DT)


PD_DURATION = 6.0  # long after-motion record for the residual-vibration spectrum


@pytest.fixture(scope="module")
def exact_runs(beam, beam_traj):
    reg = simulate(beam, StateTrajectoryRegulator(beam, DT, trajectory=beam_traj), reference(), DUR,
                   beam.initial_state(), tracked_output="tip")
    pd = simulate(beam, JointPDTracking(beam, DT), reference(), PD_DURATION, beam.initial_state(),
                  tracked_output="tip")
    return reg, pd


def _rms(e):
    return float(np.sqrt(np.mean(e**2)))


def test_regulator_tracks_the_tip_and_joint_level_tracking_does_not(exact_runs):
    reg, pd = exact_runs
    same = pd.t < DUR
    # spec Sect. 3.3 band on the exact model: regulator RMS <= 1e-2 x joint-level RMS (issue: >= 5x)
    assert _rms(reg["e"]) <= 1e-2 * _rms(pd["e"][same])
    # the regulator error is the ZOH/sampling residual of an exact inverse: tens of microradians
    assert np.abs(reg["e"]).max() < 1e-4
    # joint-level tracking: the hubs follow their (rigid) reference better than the tip does
    assert _rms((pd["ref"] - pd["theta"])[same]) < _rms(pd["e"][same])


def test_joint_level_residual_vibration_is_the_slowest_closed_loop_pair(beam, exact_runs):
    """Spec Sect. 3.3 claim 2 expects ringing at the first mode (~4.7 Hz); the linearised joint-PD loop
    predicts the residual instead at its slowest, lightly damped pair (~0.42 Hz), and so does the run."""
    _, pd = exact_runs
    after = pd.t > PRE + T
    e = pd["e"][after, 1]
    x = (e - e.mean()) * np.hanning(e.size)
    f = np.fft.rfftfreq(8 * x.size, DT)
    f_peak = f[np.argmax(np.abs(np.fft.rfft(x, 8 * x.size)))]
    A, B = beam.rest_jacobians(np.r_[np.pi / 4, np.pi / 4, 0.0, 0.0])
    K = np.zeros((2, 8))
    K[:, :2], K[:, 4:6] = np.diag([11.5, 6.0]), np.diag([2.0, 0.8])
    lam = np.linalg.eigvals(A - B @ K)
    slowest = lam[np.argmax(lam.real)]
    # resolution of a 4.3 s record with Hann window and 8x zero padding: about 0.05 Hz
    assert f_peak == pytest.approx(abs(slowest.imag) / (2 * np.pi), abs=0.05)
    first_mode_hz = np.sqrt(beam.stiffness_matrix()[0, 0]) / (2 * np.pi)  # 4.70 Hz
    assert abs(f_peak - first_mode_hz) > 3.0


def test_closed_loop_from_the_exact_initial_state_equals_open_loop():
    lin = LinearFlexarm()
    traj = BoundedInverse(lin).solve(reference(), 0.0, DUR, DT)
    _, e_closed = tip_error(lin, StateTrajectoryRegulator(lin, DT, trajectory=traj))
    _, e_open = tip_error(lin, StateTrajectoryRegulator(lin, DT, trajectory=traj, feedback=False))
    # open loop: the O(T^2) ZOH residual of the exact inverse (spec T4 band 1e-5 rad); closed
    # loop: the fast LQR gains react to that intersample residual, a few 1e-5 rad, no more
    assert e_open.max() < 1e-5
    assert e_closed.max() < 1e-4


def test_regulator_recovers_from_a_perturbed_initial_state(beam, beam_traj):
    x0 = beam_traj.state[0] + np.r_[0.02, -0.02, 0.005, 0.001, 0, 0, 0, 0]
    _, e = tip_error(beam, StateTrajectoryRegulator(beam, DT, trajectory=beam_traj), x0=x0)
    assert e[0] > 0.01
    # decays: the envelope over successive 0.5 s windows shrinks monotonically, and by more
    # than the slowest closed-loop pole alone (-1.87 rad/s over 2.5 s: 1e-2) over the run
    env = [e[i:i + 500].max() for i in range(0, 3000, 500)]
    assert all(b < a for a, b in zip(env, env[1:], strict=False))
    assert env[-1] < 1e-2 * env[0]
    assert e[-100:].max() < 1e-4


def test_regulator_with_an_unmodelled_payload_converges_and_beats_joint_tracking(beam, beam_traj):
    plant = beam.with_parameters(payload_mass=0.1 * beam.params.m2)  # 10 % of the forearm mass at the tip
    long = 5.0
    reg, e = tip_error(plant, StateTrajectoryRegulator(beam, DT, trajectory=beam_traj), duration=long)
    assert e[-300:].max() < 0.01 * e.max()  # converges after the motion (slow LQR pair)
    _, e_pd = tip_error(plant, JointPDTracking(beam, DT), duration=long)
    assert _rms(reg["e"]) < _rms(e_pd)


def test_without_pre_actuation_tracking_is_asymptotic_not_exact(beam):
    # motion from t = 0, simulation from rest at t = 0: x(0) != x_d(0), a transient that decays
    ref = reference(start=0.0)
    ctrl = StateTrajectoryRegulator(beam, DT, window_s=(-PRE, T + POST))
    _, e = tip_error(beam, ctrl, duration=T + POST, ref=ref)
    assert e[:300].max() > 1e-4  # the missing pre-actuation shows as an initial error
    assert e[-100:].max() < 0.1 * e.max()


def test_lqr_gain_matches_the_spec_closed_loop_and_rejects_slow_sampling():
    lin = LinearFlexarm()
    K = lqr_gain(lin, np.zeros(4))
    A, B = lin.rest_jacobians()
    re = np.linalg.eigvals(A - B @ K).real
    # spec Sect. 2.7: real parts between -1.87 and -284 rad/s
    assert re.max() == pytest.approx(-1.87, rel=5e-3)
    assert re.min() == pytest.approx(-284, rel=5e-3)
    with pytest.raises(ParameterError, match="sampled at"):
        lqr_gain(lin, np.zeros(4), period_s=0.02)


def test_iterative_learning_contracts_by_one_minus_gain_on_the_exact_linear_arm():
    """Spec T11: with the exact non-causal inverse as Gamma the error contracts by (1 - gamma) per trial."""
    from flexarm.analysis.iterative_learning import IterativeLearningTipController

    lin = LinearFlexarm()
    ilc = IterativeLearningTipController(lin, DT, gain=0.5)
    learned = ilc.learn(lin, reference(), DUR, trials=4, start="zero")
    # the update is linear and exact up to the O(dt^2) differentiation of e: 0.5 to 1e-6
    np.testing.assert_allclose(ilc.history.contraction, 0.5, atol=1e-6)
    bounded = BoundedInverse(lin).solve(reference(), 0.0, DUR, DT)
    gap = np.abs(learned.tau - bounded.tau).max() / np.abs(bounded.tau).max()
    assert gap == pytest.approx(0.5**4, rel=1e-3)  # converges to the Method-A/B torque
