"""Complete elastic-joint model (De Luca 1998, (2.1)-(2.5)): physics checks against things
that cannot be tuned (closed form, Pinocchio with rotors as bodies, energy, the reduced model)."""

import doctest

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

import flexarm.models.elastic_joint_complete as ejc
from flexarm.errors import ParameterError, ShapeError
from flexarm.models.elastic_joint import ElasticJointRobot
from flexarm.models.elastic_joint_complete import (
    CompleteElasticJointRobot,
    PlanarElasticArmData,
    pinocchio_rotor_model,
)
from flexarm.models.planar2r import GeTwoLinkArm

ARMS = {"2r": PlanarElasticArmData.deluca_2r(), "3r": PlanarElasticArmData.deluca_3r()}


def random_state(robot, rng, scale=1.0):
    return scale * rng.normal(size=4 * robot.n)


def test_docstring_examples():
    failures, tried = doctest.testmod(ejc, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert tried > 0 and failures == 0


def test_2r_matches_spec_closed_form(rng):
    """Spec §4.1-4.4: B = [[a1 + 2 a2 c2, a3 + a2 c2], [., a3]], c, g, S12 = 0.05, J = 0.5."""
    robot = CompleteElasticJointRobot(ARMS["2r"])
    a1, a2, a3 = 1.0883333333333334, 0.25, 1.0 / 6.0  # spec §4.4 "derived", with I_r2 in a1
    g0, m1, m2, mr2, l1, d1, d2 = 9.81, 2.0, 2.0, 1.0, 0.5, 0.25, 0.25
    for _ in range(5):
        q, dq = rng.normal(size=2), rng.normal(size=2)
        c2, s2 = np.cos(q[1]), np.sin(q[1])
        b = np.array([[a1 + 2 * a2 * c2, a3 + a2 * c2], [a3 + a2 * c2, a3]])
        c = np.array([-a2 * s2 * (2 * dq[0] * dq[1] + dq[1] ** 2), a2 * s2 * dq[0] ** 2])
        g = g0 * np.array([(m1 * d1 + (m2 + mr2) * l1) * np.cos(q[0]) + m2 * d2 * np.cos(q.sum()),
                           m2 * d2 * np.cos(q.sum())])
        np.testing.assert_allclose(robot.chain.mass_matrix(q), b, rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(robot.chain.coriolis(q, dq), c, rtol=1e-12, atol=1e-13)
        np.testing.assert_allclose(robot.chain.gravity(q), g, rtol=1e-13)
    np.testing.assert_allclose(robot.S, [[0.0, 0.05], [0.0, 0.0]], atol=1e-15)
    np.testing.assert_allclose(robot.J, [0.5, 0.5])


@pytest.mark.parametrize("arm", ARMS)
def test_inertia_matches_pinocchio_with_rotor_bodies(arm, rng):
    """Rotors as Pinocchio bodies on the preceding links: T^T M T = [[B, S], [S^T, J]] (2.1),
    and the link-side bias terms agree. Tolerance: rounding of both libraries (1e-12)."""
    data = ARMS[arm]
    robot = CompleteElasticJointRobot(data)
    model, order = pinocchio_rotor_model(data)
    pdata = model.createData()
    n = data.n
    t = np.diag(np.concatenate([np.ones(n), data.array("gear_ratio")]))
    for _ in range(5):
        q, psi, dq = rng.normal(size=n), rng.normal(size=n), rng.normal(size=n)
        z = np.zeros(2 * n)
        z[order] = np.concatenate([q, psi])
        m = pin.crba(model, pdata, z)
        m = (np.triu(m) + np.triu(m, 1).T)[np.ix_(order, order)]
        np.testing.assert_allclose(t @ m @ t, robot.inertia_matrix(q), atol=1e-12)
        dz = np.zeros(2 * n)
        dz[order[:n]] = dq
        nle = pin.nonLinearEffects(model, pdata, z, dz)[order]
        np.testing.assert_allclose(nle[:n], robot.chain.bias(q, dq), atol=1e-12)
        np.testing.assert_allclose(nle[n:], 0.0, atol=1e-12)  # constant S: no rotor bias


@pytest.mark.parametrize("arm", ARMS)
def test_structure_of_s_and_definiteness(arm, rng):
    """Property 2.1: S strictly upper triangular, S_ij = n_j I_rj; the block inertia is PD."""
    data = ARMS[arm]
    robot = CompleteElasticJointRobot(data)
    n = data.n
    expected = np.array([[data.gear_ratio[j] * data.rotor_inertia_kgm2[j] if i < j else 0.0
                          for j in range(n)] for i in range(n)])
    np.testing.assert_array_equal(robot.S, expected)
    for _ in range(5):
        big = robot.inertia_matrix(rng.normal(size=n) * 3)
        np.testing.assert_array_equal(big, big.T)
        assert np.linalg.eigvalsh(big).min() > 0


@pytest.mark.parametrize("arm", ARMS)
def test_moment_balance_agrees_with_energy_mass_matrix(arm, rng):
    """Two independent formulas: Newton-Euler h(q, dq, ddq) - h(q, dq, 0) = B(q) ddq (energy
    form), and the Christoffel C has dB/dt - 2C skew and C dq = c."""
    robot = CompleteElasticJointRobot(ARMS[arm])
    chain, n = robot.chain, robot.n
    for _ in range(5):
        q, dq, ddq = rng.normal(size=(3, n))
        lin = chain.inverse_dynamics(q, dq, ddq) - chain.bias(q, dq)
        np.testing.assert_allclose(lin, chain.mass_matrix(q) @ ddq, rtol=1e-12, atol=1e-12)
        c = chain.coriolis_matrix(q, dq)
        np.testing.assert_allclose(c @ dq, chain.coriolis(q, dq), atol=1e-12)
        h = 1e-6
        bdot = (chain.mass_matrix(q + h * dq) - chain.mass_matrix(q - h * dq)) / (2 * h)
        skew = bdot - 2 * c
        np.testing.assert_allclose(skew, -skew.T, atol=1e-8)


@pytest.mark.parametrize("arm", ARMS)
def test_jet_derivatives_match_finite_differences(arm, rng):
    """d^k h/dt^k from the jets against central differences of h along a polynomial q(t)."""
    robot = CompleteElasticJointRobot(ARMS[arm])
    chain, n, m = robot.chain, robot.n, 4
    coeffs = rng.normal(size=(m + 3, n)) * 0.5  # q(t) = sum_k coeffs_k t^k / k!
    fact = np.cumprod(np.r_[1.0, np.arange(1, m + 3)])

    def q_derivs(t):
        out = np.zeros((m + 3, n))
        for j in range(m + 3):
            for k in range(j, m + 3):
                out[j] += coeffs[k] * t ** (k - j) / fact[k - j]
        return out

    def h_at(t):
        qd = q_derivs(t)
        return chain.inverse_dynamics(qd[0], qd[1], qd[2])

    jet = chain.inverse_dynamics_derivatives(q_derivs(0.0))
    step = 1e-3
    np.testing.assert_allclose(jet[0], h_at(0.0), atol=1e-12)
    d1 = (h_at(step) - h_at(-step)) / (2 * step)
    d2 = (h_at(step) - 2 * h_at(0.0) + h_at(-step)) / step**2
    np.testing.assert_allclose(jet[1], d1, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(jet[2], d2, rtol=1e-4, atol=1e-4)
    # higher orders: differentiate the jet of order k once more by central differences
    for k in range(2, m):
        dk = (chain.inverse_dynamics_derivatives(q_derivs(step))[k]
              - chain.inverse_dynamics_derivatives(q_derivs(-step))[k]) / (2 * step)
        np.testing.assert_allclose(jet[k + 1], dk, rtol=1e-5, atol=1e-4 * (1 + np.abs(dk).max()))


@pytest.mark.parametrize("arm", ARMS)
def test_energy_is_conserved_without_damping_and_input(arm, rng):
    """Undamped, unforced, with gravity: E(t) constant to the integrator's tolerance."""
    robot = CompleteElasticJointRobot(ARMS[arm])
    n = robot.n
    x0 = robot.initial_state(q=rng.normal(size=n), dq=rng.normal(size=n), theta="static")
    x0[n:2 * n] += 0.05  # twist the springs
    zero = np.zeros(n)
    sol = solve_ivp(lambda t, x: robot.dynamics(t, x, zero, zero), (0.0, 1.0), x0,
                    method="DOP853", rtol=1e-11, atol=1e-12)
    energy = np.array([robot.energy(x) for x in sol.y.T])
    assert np.ptp(energy) < 1e-9 * max(1.0, abs(energy[0]))
    # sanity: the motion exchanges energy between forms (not a trivial rest state)
    assert np.ptp(sol.y[:n]) > 0.05


@pytest.mark.parametrize("arm", ARMS)
def test_without_coupling_equals_reduced_model(arm, rng):
    """S = 0: identical right-hand side to the foundation's ElasticJointRobot on the chain."""
    data = ARMS[arm]
    plant = CompleteElasticJointRobot(data, coupling=False, joint_damping=0.3, motor_viscous=0.2,
                                      motor_coulomb=0.1)
    reduced = plant.reduced()
    assert isinstance(reduced, ElasticJointRobot)
    for _ in range(5):
        x, u, w = random_state(plant, rng), rng.normal(size=data.n), rng.normal(size=data.n)
        np.testing.assert_allclose(plant.dynamics(0.0, x, u, w), reduced.dynamics(0.0, x, u, w),
                                   rtol=1e-12, atol=1e-12)
        assert plant.energy(x) == pytest.approx(reduced.energy(x), rel=1e-12)
    # the complete model differs exactly by the coupling
    full = CompleteElasticJointRobot(data)
    x = random_state(full, rng)
    assert np.abs(full.dynamics(0, x, np.zeros(data.n), np.zeros(data.n))
                  - plant.dynamics(0, x, np.zeros(data.n), np.zeros(data.n))).max() > 1e-3


def test_2r_reduced_equals_foundation_closed_form(rng):
    """Independent closed form: the foundation's Ge arm with p1..p5 of the same physical data."""
    data = ARMS["2r"]
    plant = CompleteElasticJointRobot(data, coupling=False)
    a1, a2, a3 = 1.0883333333333334, 0.25, 1.0 / 6.0
    p = [a1 - a3, a3, a2, 2.0 * 0.25 + 3.0 * 0.5, 2.0 * 0.25]
    ge = ElasticJointRobot(GeTwoLinkArm(p, g=9.81), stiffness=plant.K, motor_inertia=plant.J)
    for _ in range(5):
        x, u = random_state(plant, rng), rng.normal(size=2)
        np.testing.assert_allclose(plant.dynamics(0, x, u, np.zeros(2)), ge.dynamics(0, x, u, np.zeros(2)),
                                   rtol=1e-12, atol=1e-11)


@pytest.mark.parametrize("coupling", [True, False])
@pytest.mark.parametrize("arm", ARMS)
def test_compiled_rhs_equals_python(arm, coupling, rng):
    """The compiled sweep (planar_link_chain_compiled) against the jet kernel of dynamics()."""
    plant = CompleteElasticJointRobot(ARMS[arm], coupling=coupling, joint_damping=0.3,
                                      motor_viscous=0.1, motor_coulomb=0.2)
    f, params = plant.compiled_rhs()
    for _ in range(20):
        x, u, w = random_state(plant, rng), rng.normal(size=plant.n), rng.normal(size=plant.n)
        np.testing.assert_allclose(f(x, u, w, params), plant.dynamics(0.0, x, u, w), rtol=1e-13, atol=1e-12)
    n = plant.n
    assert np.all(np.isnan(f(np.full(4 * n, np.inf), np.zeros(n), np.zeros(n), params)))


def test_static_equilibrium_and_outputs():
    plant = CompleteElasticJointRobot(ARMS["2r"])
    x = plant.initial_state(q=[0.0, 0.0])
    np.testing.assert_allclose(plant.dynamics(0, x, plant.K * (x[2:4] - x[:2]), np.zeros(2)), 0.0,
                               atol=1e-12)
    # spec §4.4: static deflection at the horizontal pose ~ 0.12 rad on joint 1
    assert x[2] - x[0] == pytest.approx(0.12, abs=0.005)
    out = plant.outputs(x)
    np.testing.assert_allclose(out["ee_position"], [1.0, 0.0, 0.0], atol=1e-15)


def test_bad_data_is_rejected_with_the_field_named():
    with pytest.raises(ParameterError, match="stiffness_Nm_rad"):
        PlanarElasticArmData.deluca_2r(stiffness_Nm_rad=(200.0, -1.0))
    with pytest.raises(ShapeError, match="rotor_inertia_kgm2"):
        PlanarElasticArmData.deluca_2r(rotor_inertia_kgm2=(0.1, 0.1, 0.1))
    with pytest.raises(ParameterError, match="link 2"):
        PlanarElasticArmData.deluca_2r(link_mass_kg=(2.0, 0.0), link_inertia_kgm2=(0.1, 0.0))
    plant = CompleteElasticJointRobot(ARMS["2r"])
    with pytest.raises(ShapeError, match="x: expected shape"):
        plant.dynamics(0.0, np.zeros(6), np.zeros(2), np.zeros(2))
    with pytest.raises(ParameterError, match="plant.initial.theta"):
        plant.initial_state(q=[0, 0], theta="loose")
