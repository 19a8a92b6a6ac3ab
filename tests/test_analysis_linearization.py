"""Plant linearization (python-control models) and the sampled closed-loop linearization."""

import numpy as np
import pytest

from flexarm.analysis.closed_loop import sampled_closed_loop
from flexarm.control.pd import PDGravity
from flexarm.models.elastic_joint import ElasticJointRobot
from flexarm.models.library import ge_elastic_2link
from flexarm.models.parallel_h4_truth import h4_truth
from flexarm.models.rigid_arm import DHLink, RigidArm
from flexarm.paths.references import Constant
from flexarm.sim import simulate


def pinocchio_elastic_arm():
    inertia = ((0.01, 0, 0), (0, 0.05, 0), (0, 0, 0.05))
    links = [DHLink(a=0.5, alpha=alpha, d=0.1, mass=2.0, com=(-0.25, 0.01, 0), inertia=inertia)
             for alpha in (np.pi / 2, 0.0, 0.0)]
    return ElasticJointRobot(RigidArm.from_dh(links), [100.0, 200.0, 300.0], [0.1, 0.2, 0.3],
                             joint_damping=0.5, motor_viscous=0.1, motor_coulomb=0.2)


def fd_jacobian(f, x, h=1e-5):
    return np.column_stack([(f(x + d) - f(x - d)) / (2 * h) for d in h * np.eye(x.size)])


PLANTS = {"pinocchio elastic 3R (ABA derivatives)": pinocchio_elastic_arm,
          "Ge elastic 2-link (closed form)": ge_elastic_2link,
          "H4 parallel robot (finite differences)": lambda: h4_truth("M1")}


@pytest.mark.parametrize("name", PLANTS)
def test_linearize_matches_finite_differences(name):
    plant = PLANTS[name]()
    rng = np.random.default_rng(3)
    if name.startswith("H4"):
        x = np.r_[plant.kinematics.igm(plant.kinematics.centre), 0.3 * rng.normal(size=4)]
    else:
        x = 0.3 * rng.normal(size=plant.n_states)
    u = rng.normal(size=plant.n_inputs)
    w = plant.zero_disturbance()
    sys = plant.linearize(x, u)
    A = fd_jacobian(lambda xx: plant.dynamics(0.0, xx, u, w), x)
    B = fd_jacobian(lambda uu: plant.dynamics(0.0, x, uu, w), u)
    ours = np.sort_complex(np.linalg.eigvals(sys.A))
    theirs = np.linalg.eigvals(A)
    for lam in ours:
        assert np.min(np.abs(theirs - lam)) <= 1e-6 * max(1.0, abs(lam))
    np.testing.assert_allclose(sys.B, B, rtol=1e-6, atol=1e-6 * np.max(np.abs(B)))
    assert list(sys.state_labels) == list(plant.state_labels)
    assert list(sys.input_labels) == list(plant.input_labels)
    assert "q[0]" in sys.output_labels and sys.noutputs == sys.C.shape[0]


def test_pinocchio_derivatives_are_analytical():
    """RigidArm uses computeABADerivatives: equal to the finite differences of ABA."""
    arm = pinocchio_elastic_arm().rigid
    rng = np.random.default_rng(1)
    q, dq, tau = rng.normal(size=(3, 3))
    d_q, d_dq, m_inv = arm.forward_dynamics_derivatives(q, dq, tau)

    def aba(qq, vv):
        return np.linalg.solve(arm.mass_matrix(qq), tau - arm.bias(qq, vv))

    np.testing.assert_allclose(d_q, fd_jacobian(lambda qq: aba(qq, dq), q), rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(d_dq, fd_jacobian(lambda vv: aba(q, vv), dq), rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(m_inv, np.linalg.inv(arm.mass_matrix(q)), rtol=1e-10)


def lightly_damped_loop():
    plant = ge_elastic_2link(stiffness_Nm_rad=100.0)
    ctrl = PDGravity(plant, 0.01, kp=[300.0, 150.0], kd=[8.0, 3.0])
    q_d = np.array([0.4, -0.3])
    return plant, ctrl, Constant(q_d), plant.initial_state(q=q_d)


def single_joint_loop(f=1.0):
    """One elastic joint turning about a vertical axis (no gravity torque) under PD."""
    link = DHLink(a=0.5, alpha=0.0, d=0.0, mass=2.0, com=(-0.25, 0, 0),
                  inertia=((0, 0, 0), (0, 0, 0), (0, 0, 0.05)))
    plant = ElasticJointRobot(RigidArm.from_dh([link], gravity=(0.0, 0.0, -9.81)), 50.0, 0.05,
                              joint_damping=0.05)
    ctrl = PDGravity(plant, 0.02, kp=20.0 * f, kd=1.0 * f)
    return plant, ctrl, Constant([0.2]), plant.initial_state(q=[0.2])


@pytest.mark.parametrize("case, delay", [("two-link", 0), ("single joint", 0),
                                         ("single joint", 1)])
def test_sampled_loop_poles_predict_the_decay_of_a_perturbation(case, delay):
    """Perturb the simulated loop by 1e-6 along the slowest mode; that mode's coordinate
    w^H (X_k - X*) (w its left eigenvector; X holds the delayed command where there is one)
    grows or decays in the simulation at the rate of the discrete pole within 5 %."""
    plant, ctrl, ref, x_eq = (lightly_damped_loop if case == "two-link" else single_joint_loop)()
    loop = sampled_closed_loop(plant, ctrl, ref, x_eq, delay_steps=delay)
    vals, right = np.linalg.eig(loop.model.A)
    k = int(np.argmax(np.abs(vals)))
    left = np.linalg.inv(right)[k]
    rate = np.log(np.abs(vals[k])) / ctrl.period_s
    assert 0.05 < abs(rate) < 5.0  # slow growth or decay: a rate worth measuring
    nx = plant.n_states
    x0 = loop.x_eq + 1e-6 * np.real(right[:nx, k]) / np.max(np.abs(right[:nx, k]))
    res = simulate(plant, ctrl, ref, 3.0, x0, delay_steps=delay, compiled_loop=False)
    X = res["x"] - loop.x_eq
    if delay:  # the delayed command the plant received over [t_k, t_k+1)
        X = np.hstack([X, np.vstack([np.zeros((1, plant.n_inputs)), res["u_cmd"][:-1]])])
    c = X @ left
    measured = (np.log(np.abs(c[-1])) - np.log(np.abs(c[0]))) / (res.t[-1] - res.t[0])
    assert measured == pytest.approx(rate, rel=0.05)


def test_loop_broken_at_an_input_closes_back_to_the_closed_loop():
    """Unit negative feedback around :meth:`loop_at_input` gives the closed loop's poles, and its
    frequency response is the one built by hand from the ZOH plant and the PD's D_k."""
    import control

    plant, ctrl, ref, x_eq = lightly_damped_loop()
    loop = sampled_closed_loop(plant, ctrl, ref, x_eq)
    K = loop.controller
    P = control.c2d(loop.plant[[loop.plant.output_labels.index(n) for n in K.input_labels], :],
                    ctrl.period_s, "zoh")
    for i in (0, 1):
        L = loop.loop_at_input(i)
        closed = np.sort_complex(np.linalg.eigvals(L.A - L.B @ L.C))
        np.testing.assert_allclose(closed, np.sort_complex(loop.poles_z), atol=1e-9)
        j = 1 - i  # the other input's loop closed
        L2 = control.ss(P.A + P.B[:, [j]] @ K.D[[j]] @ P.C, P.B[:, [i]], -K.D[[i]] @ P.C, 0,
                        ctrl.period_s)
        z = np.exp(1j * np.logspace(-1, np.log10(np.pi / ctrl.period_s) - 0.01, 200)
                   * ctrl.period_s)
        np.testing.assert_allclose(L(z), L2(z), rtol=1e-8)


def test_margins_of_a_single_joint_loop():
    """One elastic joint under PD: the upper gain margin is the factor on
    (K_p, K_d) at which the loop's poles reach the unit circle; the phase margin is the angle
    of -K P(z), built independently, at its unit-gain frequency."""
    import control

    def loop_with(f):
        return sampled_closed_loop(*single_joint_loop(f))

    loop = loop_with(1.0)
    m = loop.margins()[0]
    gm = m["gain_margin_upper"]
    assert 1 < gm < 100
    assert np.max(np.abs(loop_with(0.999 * gm).poles_z)) < 1 < np.max(
        np.abs(loop_with(1.001 * gm).poles_z))
    K = loop.controller
    P = control.c2d(loop.plant[[loop.plant.output_labels.index(n) for n in K.input_labels], :],
                    0.02, "zoh")
    L = -K.D * P
    z = np.exp(1j * m["gain_crossover_rad_s"] * 0.02)
    assert abs(L(z)) == pytest.approx(1.0, abs=1e-9)
    assert m["phase_margin_deg"] == pytest.approx(180 + np.degrees(np.angle(L(z))), abs=1e-6)
    assert 0 < m["phase_margin_deg"] < 90
