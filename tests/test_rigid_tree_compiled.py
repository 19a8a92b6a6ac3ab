"""The compiled RNEA / CRBA / frame kinematics equal Pinocchio, and the compiled elastic-joint
right-hand side on them equals the readable one."""

import numpy as np
import pinocchio as pin
import pytest

from flexarm.control.pd import PDGravity
from flexarm.models import rigid_tree_compiled as tree
from flexarm.models.comau_racer import comau_racer_elastic, comau_racer_rigid
from flexarm.models.library import planar2r_elastic
from flexarm.models.planar3r_elastic import planar3r_elastic, planar3r_rigid
from flexarm.models.rigid_arm import ArmTerms, RigidArm
from flexarm.paths.references import Sinusoid
from flexarm.sim import simulate


def _sample_arm():
    """Pinocchio's sample manipulator: joints about x, y and z, a tilted gravity."""
    model = pin.buildSampleModelManipulator()
    model.gravity = pin.Motion(np.array([0.5, -1.0, -9.81]), np.zeros(3))
    return RigidArm(model, model.frames[model.nframes - 1].name, ("urdf", "", None, ()))


def _mixed_arm():
    """Unaligned revolute and prismatic, prismatic y, revolute x joints; random placements,
    inertias and end-effector frame."""
    rng = np.random.default_rng(3)
    model, parent = pin.Model(), 0
    axis = np.array([0.3, 0.4, 0.866])
    joints = (pin.JointModelRevoluteUnaligned(axis / np.linalg.norm(axis)),
              pin.JointModelPY(), pin.JointModelPrismaticUnaligned(np.array([0.6, 0.0, 0.8])),
              pin.JointModelRX())
    for i, joint in enumerate(joints):
        placement = pin.SE3(pin.utils.rpyToMatrix(*rng.uniform(-1, 1, 3)), rng.uniform(-0.5, 0.5, 3))
        parent = model.addJoint(parent, joint, placement, f"j{i}")
        a = rng.uniform(-1, 1, (3, 3))
        model.appendBodyToJoint(parent, pin.Inertia(rng.uniform(1, 3), rng.uniform(-0.3, 0.3, 3),
                                                    a @ a.T + 0.1 * np.eye(3)), pin.SE3.Identity())
    model.addFrame(pin.Frame("ee", parent, pin.SE3(pin.utils.rpyToMatrix(0.1, 0.2, 0.3),
                                                   np.array([0.1, 0.2, 0.3])), pin.FrameType.OP_FRAME))
    return RigidArm(model, "ee", ("urdf", "", None, ()))


ARMS = {"comau_racer": comau_racer_rigid, "comau_racer_payload": lambda: comau_racer_rigid(7.0),
        "planar3r": planar3r_rigid, "planar2r": lambda: planar2r_elastic().rigid,
        "sample_xyz": _sample_arm, "mixed_joints": _mixed_arm}


def _close(got, want, what):
    """Equal to 1e-12 relative to the largest entry (absolute below 1)."""
    scale = max(1.0, float(np.max(np.abs(want))))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * scale, err_msg=what)


@pytest.mark.parametrize("name", ARMS)
def test_tree_equals_pinocchio(name):
    arm = ARMS[name]()
    terms = ArmTerms(arm)
    _, p = arm.compiled()
    rng = np.random.default_rng(12)
    for _ in range(20):
        q, dq, ddq = (rng.uniform(-np.pi, np.pi, arm.n) for _ in range(3))
        _close(tree.tree_mass_matrix(q, p), arm.mass_matrix(q), "M")
        _close(tree.tree_bias(q, dq, p), arm.bias(q, dq), "nonlinear effects")
        _close(tree.tree_gravity(q, p), arm.gravity(q), "gravity")
        _close(tree.tree_inverse_dynamics(q, dq, ddq, p), arm.inverse_dynamics(q, dq, ddq), "rnea")
        pos, rot = tree.tree_frame_pose(q, p)
        want_pos, want_rot = arm.forward_kinematics(q)
        _close(pos, want_pos, "TCP position")
        _close(rot, want_rot, "TCP rotation")
        _close(tree.tree_frame_jacobian(q, p), arm.jacobian(q), "TCP Jacobian")
        for got, want, what in zip(tree.tree_terms(q, dq, p), terms(q, dq),
                                   ("p", "R", "J", "J_dot dq", "M", "bias"), strict=True):
            _close(got, want, f"tree_terms {what}")
        for got, want, what in zip(tree.tree_frame_jacobian_mass(q, p),
                                   (want_pos, arm.jacobian(q), arm.mass_matrix(q)), "pJM", strict=True):
            _close(got, want, f"tree_frame_jacobian_mass {what}")
        # ddq = M^-1 (tau - n): the solve amplifies round-off by cond(M)
        M = arm.mass_matrix(q)
        ddq_ref = np.linalg.solve(M, ddq - arm.bias(q, dq))
        tol = 1e-15 * np.linalg.cond(M) * np.max(np.abs(ddq_ref))
        np.testing.assert_allclose(tree.tree_forward_dynamics(q, dq, ddq, p), ddq_ref, rtol=0, atol=tol)


def test_unsupported_joint_has_no_compiled_form():
    """A free-flyer (nq != nv) or spherical joint is not exported: the arm stays Pinocchio-only."""
    model = pin.Model()
    model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    assert tree.pack_tree(model, 0) is None


@pytest.mark.parametrize("plant", [
    planar3r_elastic(), comau_racer_elastic(motor_viscous=0.3),
    planar2r_elastic(joint_damping=2.0)], ids=["planar3r", "comau_ee_force", "planar2r_damped"])
def test_compiled_elastic_rhs_equals_python(plant):
    f, p = plant.compiled_rhs()
    rng = np.random.default_rng(4)
    for _ in range(20):
        x = rng.uniform(-2.0, 2.0, plant.n_states)
        u = rng.uniform(-50.0, 50.0, plant.n_inputs)
        w = rng.uniform(-30.0, 30.0, plant.n_disturbances)
        want = plant.dynamics(0.0, x, u, w)
        # ddq solves M ddq = tau: round-off amplified by cond(M)
        cond = np.linalg.cond(plant.rigid.mass_matrix(x[:plant.n]))
        np.testing.assert_allclose(f(x, u, w, p), want, rtol=0,
                                   atol=1e-15 * cond * np.max(np.abs(want)))


def test_path_frame_force_needs_an_attached_path():
    """The path-frame force projects the TCP onto the path: none attached, none compiled."""
    assert comau_racer_elastic(force_frame="path").compiled_rhs() is None


def test_pinocchio_plant_runs_the_compiled_loop():
    """PD on a Pinocchio arm now runs the compiled loop and equals the readable loop."""
    plant = planar3r_elastic()
    ctrl = PDGravity(plant, 1e-3, kp=[400.0, 300.0, 100.0], kd=[40.0, 30.0, 10.0])
    ref = Sinusoid(amplitude=[0.2, 0.1, 0.1], omega_rad_s=6.0, offset=[0.1, 0.2, -0.1])
    x0 = plant.initial_state(q=[0.1, 0.2, -0.1])
    fast = simulate(plant, ctrl, ref, 0.2, x0, substep_s=1e-4)
    slow = simulate(plant, ctrl, ref, 0.2, x0, substep_s=1e-4, compiled=False, compiled_loop=False)
    assert fast.meta["compiled_loop"] and not slow.meta["compiled_loop"]
    np.testing.assert_allclose(fast["u"], slow["u"], rtol=0, atol=1e-9 * np.max(np.abs(slow["u"])))
    np.testing.assert_allclose(fast["q"], slow["q"], rtol=0, atol=1e-9)
