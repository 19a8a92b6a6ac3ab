"""Rigid-arm models: definiteness, skew symmetry, closed form vs Pinocchio, regressor."""

import pickle

import numpy as np
import pytest

from flexarm.errors import ParameterError, ShapeError
from flexarm.models.planar2r import GeTwoLinkArm
from flexarm.models.rigid_arm import DHLink, RigidArm


def three_link_arm():
    """A spatial 3R arm (PUMA-like first three axes) with full inertia tensors."""
    inertia = ((0.05, 0.001, 0.0), (0.001, 0.04, 0.002), (0.0, 0.002, 0.03))
    return RigidArm.from_dh([
        DHLink(a=0.0, alpha=np.pi / 2, d=0.4, mass=8.0, com=(0.0, -0.1, 0.0), inertia=inertia),
        DHLink(a=0.6, alpha=0.0, d=0.1, mass=5.0, com=(-0.3, 0.0, 0.05), inertia=inertia),
        DHLink(a=0.5, alpha=0.0, d=0.0, mass=3.0, com=(-0.25, 0.01, 0.0), inertia=inertia),
    ])


ARMS = {"ge_closed_form": lambda: GeTwoLinkArm([1.66, 0.42, 0.63, 3.75, 1.25]),
        "pinocchio_3r": three_link_arm}


@pytest.mark.parametrize("name", sorted(ARMS))
def test_mass_matrix_symmetric_positive_definite(name, rng):
    arm = ARMS[name]()
    for _ in range(50):
        m = arm.mass_matrix(rng.uniform(-np.pi, np.pi, arm.n))
        np.testing.assert_allclose(m, m.T, atol=1e-14)
        assert np.min(np.linalg.eigvalsh(m)) > 1e-3


@pytest.mark.parametrize("name", sorted(ARMS))
def test_mdot_minus_2c_is_skew(name, rng):
    """x^T (dM/dt - 2C) x = 0 (Liu 2018 P2); dM/dt by central differences along dq."""
    arm = ARMS[name]()
    h = 1e-6
    for _ in range(20):
        q, dq = rng.uniform(-np.pi, np.pi, arm.n), rng.normal(size=arm.n)
        mdot = (arm.mass_matrix(q + h * dq) - arm.mass_matrix(q - h * dq)) / (2 * h)
        n = mdot - 2 * arm.coriolis_matrix(q, dq)
        # central difference error O(h^2) ~ 1e-12, roundoff ~ 1e-16/h ~ 1e-10
        np.testing.assert_allclose(n + n.T, 0.0, atol=1e-8)


def test_closed_form_ge_equals_pinocchio(ge_pair, rng):
    """Same physical arm: closed form (p1..p5) vs Pinocchio from DH, M, C dq, g to 1e-10."""
    ge, pin_arm = ge_pair
    for _ in range(100):
        q, dq = rng.uniform(-np.pi, np.pi, 2), rng.normal(scale=3.0, size=2)
        np.testing.assert_allclose(ge.mass_matrix(q), pin_arm.mass_matrix(q), atol=1e-10)
        np.testing.assert_allclose(ge.coriolis(q, dq), pin_arm.coriolis(q, dq), atol=1e-10)
        np.testing.assert_allclose(ge.gravity(q), pin_arm.gravity(q), atol=1e-10)
        c_ge, c_pin = ge.coriolis_matrix(q, dq), pin_arm.coriolis_matrix(q, dq)
        np.testing.assert_allclose(c_ge, c_pin, atol=1e-10)
        assert abs(ge.potential_energy(q) - pin_arm.potential_energy(q)) < 1e-10


def test_regressor_reproduces_dynamics(rng):
    """M a + C(q, dq) v + g = Y(q, dq, v, a) P (Liu 2018 §10.2)."""
    p = np.array([1.66, 0.42, 0.63, 3.75, 1.25])
    arm = GeTwoLinkArm(p)
    for _ in range(100):
        q, dq, v, a = (rng.normal(size=2) for _ in range(4))
        lhs = arm.mass_matrix(q) @ a + arm.coriolis_matrix(q, dq) @ v + arm.gravity(q)
        np.testing.assert_allclose(arm.regressor(q, dq, v, a) @ p, lhs, atol=1e-12)


def test_inverse_dynamics_matches_lagrangian_finite_difference(rng):
    """tau = d/dt dL/ddq - dL/dq, with the Lagrangian differentiated numerically (Pinocchio 3R)."""
    arm = three_link_arm()
    h = 1e-5
    for _ in range(5):
        q, dq, ddq = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)

        def dl_ddq(qq, vv):
            return arm.mass_matrix(qq) @ vv

        def lagrangian(qq, vv):
            return arm.kinetic_energy(qq, vv) - arm.potential_energy(qq)

        ddt = (dl_ddq(q + h * dq + 0.5 * h**2 * ddq, dq + h * ddq)
               - dl_ddq(q - h * dq + 0.5 * h**2 * ddq, dq - h * ddq)) / (2 * h)
        dl_dq = np.array([(lagrangian(q + h * e, dq) - lagrangian(q - h * e, dq)) / (2 * h)
                          for e in np.eye(3)])
        np.testing.assert_allclose(ddt - dl_dq, arm.inverse_dynamics(q, dq, ddq), atol=1e-5)


def test_jacobian_matches_finite_difference_of_kinematics(rng):
    arm = three_link_arm()
    q = rng.normal(size=3)
    h = 1e-7
    jac = arm.jacobian(q)
    for i in range(3):
        e = np.eye(3)[i]
        dp = (arm.forward_kinematics(q + h * e)[0] - arm.forward_kinematics(q - h * e)[0]) / (2 * h)
        np.testing.assert_allclose(jac[:3, i], dp, atol=1e-7)
    # dJ/dt dq against the finite difference of J along dq
    dq = rng.normal(size=3)
    jdot = (arm.jacobian(q + h * dq) - arm.jacobian(q - h * dq)) / (2 * h)
    np.testing.assert_allclose(arm.jacobian_derivative_times_dq(q, dq), jdot @ dq, atol=1e-6)


def test_rigid_arm_pickles_for_workers(rng):
    arm = three_link_arm()
    clone = pickle.loads(pickle.dumps(arm))
    q = rng.normal(size=3)
    np.testing.assert_array_equal(clone.mass_matrix(q), arm.mass_matrix(q))


def test_urdf_round_trip(tmp_path, ge_pair):
    """A URDF of the Ge arm's physical twin gives the same mass matrix as the DH build."""
    _, pin_arm = ge_pair
    urdf = tmp_path / "two_link.urdf"
    urdf.write_text("""<robot name="two_link">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0.25 0 0"/><mass value="4.9"/>
    <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0.1"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.25 0 0"/><mass value="5.0"/>
    <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0.1"/></inertial></link>
  <link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/><limit lower="-10" upper="10" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.504 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-10" upper="10" effort="1" velocity="1"/></joint>
  <joint name="jt" type="fixed"><parent link="l2"/><child link="tip"/><origin xyz="0.5 0 0"/></joint>
</robot>""")
    arm = RigidArm.from_urdf(urdf, ee_frame="tip", gravity=(0, -9.81, 0))
    q = np.array([0.3, -1.1])
    np.testing.assert_allclose(arm.mass_matrix(q), pin_arm.mass_matrix(q), atol=1e-12)
    np.testing.assert_allclose(arm.gravity(q), pin_arm.gravity(q), atol=1e-12)
    np.testing.assert_allclose(arm.forward_kinematics(q)[0], pin_arm.forward_kinematics(q)[0], atol=1e-12)


def test_bad_parameters_are_named():
    with pytest.raises(ParameterError, match="p1 p2"):
        GeTwoLinkArm([0.1, 0.1, 0.5, 1.0, 1.0])
    with pytest.raises(ShapeError, match=r"expected shape \(5,\)"):
        GeTwoLinkArm([1.0, 2.0])
    with pytest.raises(ParameterError, match="DHLink.mass"):
        DHLink(a=1.0, alpha=0.0, d=0.0, mass=-1.0)
    with pytest.raises(ShapeError, match="model.nv"):
        three_link_arm().mass_matrix(np.zeros(2))
