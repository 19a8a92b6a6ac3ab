"""H4 geometry: IGM (11)-(14), FGM (15), Jacobian (16)-(18), working volume, errors."""

import numpy as np
import pytest

from flexarm.errors import ShapeError, WorkspaceError
from flexarm.models import parallel_h4 as h4
from flexarm.models.parallel_h4 import H4Geometry, H4Kinematics

KIN = H4Kinematics()
RNG_SEED = 20050601


def random_poses(n, seed=RNG_SEED, margin=1.0):
    return KIN.random_poses(n, np.random.default_rng(seed), margin)


def test_spec_check_values_at_workspace_centre():
    # spec section 7.2 (recomputed there independently): q_i, J_q, J_x rows and J
    q = KIN.igm(KIN.centre)
    np.testing.assert_allclose(q, 0.428548, atol=5e-7)
    jx, jq = KIN.jacobian_parts(KIN.centre)
    np.testing.assert_allclose(jq, -0.140159, atol=5e-7)
    np.testing.assert_allclose(jx[0], [0.427393, 0, 0.421112, 0], atol=5e-7)
    np.testing.assert_allclose(jx[2], [0, -0.427393, 0.421112, 0.021370], atol=5e-7)
    J = KIN.jacobian(KIN.centre)
    np.testing.assert_allclose(J[0], [-0.163969, 0.163969, 0, 0], atol=5e-7)
    np.testing.assert_allclose(J[3], [0, 0, -3.279388, 3.279388], atol=5e-7)


def test_igm_satisfies_the_closure_equation_10():
    for X in random_poses(50):
        q = KIN.igm(X)
        b = h4._leg_vectors(X, q, KIN.gp)[0]
        np.testing.assert_allclose(np.linalg.norm(b, axis=1), KIN.geometry.arm_L, rtol=0, atol=1e-12)


def test_igm_and_fgm_are_inverse_on_random_workspace_poses():
    worst = 0.0
    for X in random_poses(300):
        X_back = KIN.fgm(KIN.igm(X))  # cold start from the workspace centre
        worst = max(worst, np.max(np.abs(X_back - X)))
    assert worst < 1e-10


def test_fgm_converges_quadratically_from_a_warm_start():
    # spec section 2.4: 2-3 iterations from a 20 mm / 0.02 rad offset
    for X in random_poses(30, margin=0.8):
        q, guess = KIN.igm(X), X + np.array([0.02, -0.02, 0.02, 0.02])
        err = [np.max(np.abs(h4._fgm(q, guess, KIN.gp, 0.0, k)[0] - X)) for k in (1, 2, 3, 4)]
        assert err[1] < 10 * err[0] ** 2  # quadratic convergence
        assert err[2] < 10 * err[1] ** 2 + 1e-15
        assert err[2] < 1e-9 and err[3] < 1e-13
        assert KIN.fgm_iterations(q, guess) <= 5  # 3-4 to converge, 1 more to see |dX| < 1e-12


def test_jacobian_matches_finite_differences_of_the_forward_model():
    h = 1e-6
    worst = 0.0
    for X in random_poses(30):
        q = KIN.igm(X)
        fd = np.column_stack([(KIN.fgm(q + h * e, X) - KIN.fgm(q - h * e, X)) / (2 * h)
                              for e in np.eye(4)])
        J = KIN.jacobian(X, q)
        worst = max(worst, np.max(np.abs(fd - J)) / np.max(np.abs(J)))
    # central differences: truncation O(h^2 |d3X|) and rounding O(eps / h) ~ 1e-10
    assert worst < 1e-7


def test_jacobian_inverse_matches_finite_differences_of_the_igm():
    h = 1e-6
    for X in random_poses(10, seed=3):
        fd = np.column_stack([(KIN.igm(X + h * e) - KIN.igm(X - h * e)) / (2 * h) for e in np.eye(4)])
        np.testing.assert_allclose(fd @ KIN.jacobian(X), np.eye(4), atol=1e-7)


def test_jacobian_derivative_matches_finite_differences_along_the_motion():
    rng = np.random.default_rng(7)
    h = 1e-6
    for X in random_poses(20, seed=11):
        q = KIN.igm(X)
        dq = rng.normal(0, 1.0, 4)
        J = KIN.jacobian(X, q)
        Jp = KIN.jacobian(KIN.fgm(q + h * dq, X), q + h * dq)
        Jm = KIN.jacobian(KIN.fgm(q - h * dq, X), q - h * dq)
        fd = (Jp - Jm) / (2 * h) @ dq
        exact = KIN.jacobian_derivative_times_dq(X, q, J @ dq, dq)
        np.testing.assert_allclose(exact, fd, atol=1e-6 * max(1.0, np.max(np.abs(fd))))


def test_joint_motion_inverts_the_task_motion():
    rng = np.random.default_rng(5)
    for X in random_poses(10, seed=9):
        dX, ddX = rng.normal(0, 0.1, 4), rng.normal(0, 1.0, 4)
        q, dq, ddq = KIN.joint_motion(X, dX, ddX)
        J = KIN.jacobian(X, q)
        np.testing.assert_allclose(J @ dq, dX, atol=1e-12)
        np.testing.assert_allclose(J @ ddq + KIN.jacobian_derivative_times_dq(X, q, dX, dq), ddX,
                                   atol=1e-10)


def test_workspace_is_well_conditioned():
    # spec section 7.2: condition number of diag(1, 1, 1, h) J at most 4.95 over the cube at theta = 0
    poses = random_poses(500)
    poses[:, 3] = 0.0
    corners = np.array([[sx, sy, sz, 0.0] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    poses = np.vstack([poses, KIN.centre + 0.15 * corners])
    cond = max(KIN.condition_number(X) for X in poses)
    assert 4.0 < cond < 4.96
    assert min(KIN.singularity_measure(X) for X in random_poses(200)) > 0.05


def test_compiled_kernels_equal_their_python_reference():
    for X in random_poses(5, seed=2):
        q, status, _ = h4._igm(X, KIN.gp)
        q_py, status_py, _ = h4._igm.py_func(X, KIN.gp)
        assert status == status_py == 0
        np.testing.assert_allclose(q, q_py, rtol=0, atol=1e-15)
        np.testing.assert_allclose(h4._jacobian(X, q, KIN.gp)[0],
                                   h4._jacobian.py_func(X, q, KIN.gp)[0], rtol=1e-13, atol=1e-15)
        X0 = KIN.centre
        np.testing.assert_allclose(h4._fgm(q, X0, KIN.gp, 1e-12, 20)[0],
                                   h4._fgm.py_func(q, X0, KIN.gp, 1e-12, 20)[0], atol=1e-14)


def test_unreachable_pose_names_the_pose_and_leg():
    X = KIN.centre + np.array([0.0, 0.0, -0.5, 0.0])
    with pytest.raises(WorkspaceError, match=r"X = \(0, 0, -1\.025, 0\) is unreachable: leg 1"):
        KIN.igm(X)


def test_pose_outside_the_cube_is_named():
    X = KIN.centre + np.array([0.2, 0.0, 0.0, 0.0])
    assert KIN.workspace_violation(KIN.centre) is None
    with pytest.raises(WorkspaceError, match=r"target X = \(0\.2, 0, -0\.525, 0\).*\|x - x_c\| = 0\.2 m"):
        KIN.check_workspace(X, where="target")


def test_non_converging_forward_model_raises_with_q():
    kin = H4Kinematics(fgm_max_iter=1)
    q = KIN.igm(KIN.centre + np.array([0.1, 0.1, 0.1, 0.2]))
    with pytest.raises(WorkspaceError, match=r"did not converge in 1 Newton iterations"):
        kin.fgm(q)


def test_singular_jacobian_raises_with_the_pose():
    # at the edge of the reachable set the legs are stretched: A_iB_i . dP_iB_i/dq_i = 0
    lo, hi = 0.0, 1.0  # bisection on z below the centre: reachable at lo, not at hi
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        try:
            KIN.igm(KIN.centre - np.array([0, 0, mid, 0]))
            lo = mid
        except WorkspaceError:
            hi = mid
    X = KIN.centre - np.array([0, 0, lo, 0])
    assert KIN.singularity_measure(X) < 1e-6
    with pytest.raises(WorkspaceError, match=r"Jacobian is singular at X = \(0, 0, "):
        KIN.jacobian(X)


def test_bad_shapes_and_geometry():
    with pytest.raises(ShapeError, match="X: expected a pose"):
        KIN.igm([0.0, 0.0, -0.5])
    with pytest.raises(ValueError, match="arm_L: must exceed forearm_l"):
        H4Geometry(arm_L=0.2)
