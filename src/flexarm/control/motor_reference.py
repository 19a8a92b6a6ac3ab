"""Desired motor trajectory of an elastic-joint arm from its inverse rigid model.

Liu & Huang 2018, Eqs. (45), (67)-(69): along the desired link motion ``q_d(t)`` the
elastic torque must equal the rigid inverse dynamics, ``K (theta_d - q_d) = Y_d P``, so::

    theta_d = q_d + K^-1 Y_d P,   dtheta_d = dq_d + K^-1 dY_d P,   ddtheta_d = ddq_d + K^-1 ddY_d P

with the desired regressor ``Y_d(t) = Y(q_d, dq_d, dq_d, ddq_d)`` of a model linear in its
parameters (``M a + C(q, dq) v + g = Y(q, dq, v, a) P``). The regressor's time
derivatives are taken by fourth-order central differences along the reference, so any
arm with a ``regressor`` method works; the step ``h_s`` trades truncation
(``h^4``) against round-off (``eps / h^2`` for the second derivative).

``P`` is the controller's estimate ``P_hat``, frozen while differentiating (spec O8):
the elastic-torque reference ``h_0 = Y_d P_hat`` and its derivatives are what the
corrective control (56) and the traditional fast law (92) use.
"""

from __future__ import annotations

import numpy as np

from flexarm.errors import ParameterError, TrajectoryError

# 5-point central-difference weights at offsets -2h..2h for the 1st and 2nd derivative.
_D1 = np.array([1.0, -8.0, 0.0, 8.0, -1.0]) / 12.0
_D2 = np.array([-1.0, 16.0, -30.0, 16.0, -1.0]) / 12.0


class DesiredMotorTrajectory:
    """``theta_d`` and its derivatives from the inverse model (Liu & Huang 2018, (67)-(69)).

    Parameters
    ----------
    rigid : RigidDynamics
        Link model with ``regressor(q, dq, v, a) -> (n, r)`` (e.g. ``GeTwoLinkArm``).
    stiffness : array_like, shape (n,)
        Joint stiffness K, N m/rad (positive).
    h_s : float
        Time step of the central differences, s (default 1e-3, see module docstring).

    Examples
    --------
    >>> from flexarm.models.planar2r import GeTwoLinkArm
    >>> from flexarm.paths.references import Constant
    >>> arm = GeTwoLinkArm([1.66, 0.42, 0.63, 3.75, 1.25])
    >>> mt = DesiredMotorTrajectory(arm, [1e4, 1e4])
    >>> th = mt.evaluate(0.0, Constant([0.0, 0.0]), arm.p, order=1)
    >>> np.round(th * 1e4, 4)       # static twist g(0) / K, rad x 1e4
    array([[4.905  , 1.22625],
           [0.     , 0.     ]])
    """

    def __init__(self, rigid, stiffness, h_s: float = 1e-3):
        if not hasattr(rigid, "regressor"):
            raise ParameterError(
                f"{type(rigid).__name__} has no regressor(q, dq, v, a); the inverse-model "
                "motor trajectory needs a model linear in its parameters"
            )
        self.rigid = rigid
        self.stiffness = np.broadcast_to(np.asarray(stiffness, float), (rigid.n,)).copy()
        if np.any(self.stiffness <= 0):
            raise ParameterError(f"stiffness: must be positive, got {self.stiffness.tolist()}")
        if not (h_s > 0):
            raise ParameterError(f"h_s: must be positive, got {h_s}")
        self.h_s = float(h_s)

    def desired_regressor(self, qd: np.ndarray) -> np.ndarray:
        """``Y_d = Y(q_d, dq_d, dq_d, ddq_d)`` from stacked ``qd = [q_d, dq_d, ddq_d]``."""
        return self.rigid.regressor(qd[0], qd[1], qd[1], qd[2])

    def regressor_jet(self, t: float, ref, order: int = 2) -> np.ndarray:
        """``Y_d`` and its time derivatives up to ``order`` (<= 2), shape (order+1, n, r)."""
        if order not in (0, 1, 2):
            raise TrajectoryError(f"regressor_jet: order must be 0, 1 or 2, got {order}")
        y0 = self.desired_regressor(ref.evaluate(t, 2))
        if order == 0:
            return y0[None]
        h = self.h_s
        ys = [self.desired_regressor(ref.evaluate(t + k * h, 2)) if k else y0
              for k in (-2, -1, 0, 1, 2)]
        stack = np.stack(ys)
        out = [y0, np.tensordot(_D1, stack, axes=1) / h]
        if order == 2:
            out.append(np.tensordot(_D2, stack, axes=1) / h**2)
        return np.stack(out)

    def elastic_torque_jet(self, t: float, ref, p_hat, order: int = 2) -> np.ndarray:
        """``h_0 = Y_d P_hat`` and its derivatives (P_hat frozen), shape (order+1, n), N m."""
        return self.regressor_jet(t, ref, order) @ np.asarray(p_hat, float)

    def evaluate(self, t: float, ref, p_hat, order: int = 2) -> np.ndarray:
        """``theta_d`` and its derivatives 0..order, Eqs. (67)-(69), shape (order+1, n), rad."""
        h0 = self.elastic_torque_jet(t, ref, p_hat, order)
        return ref.evaluate(t, order) + h0 / self.stiffness


def elastic_joint_parts(nominal):
    """``(rigid, K, J)`` of an elastic-joint nominal model, with a clear error otherwise.

    Parameters
    ----------
    nominal : ElasticJointRobot
        The controller's own model; its ``rigid`` arm must have a ``regressor`` and
        its parameter vector ``p`` (the "true" values the estimate is compared with).
    """
    for attr in ("rigid", "K", "J"):
        if not hasattr(nominal, attr):
            raise ParameterError(
                f"controller nominal model: expected an elastic-joint robot with '{attr}', "
                f"got {type(nominal).__name__}"
            )
    rigid = nominal.rigid
    if not hasattr(rigid, "regressor"):
        raise ParameterError(
            f"controller nominal model: the rigid arm {type(rigid).__name__} has no "
            "regressor(q, dq, v, a); adaptive controllers need a model linear in P"
        )
    return rigid, np.asarray(nominal.K, float), np.asarray(nominal.J, float)


def slow_manifold_torque(rigid, q, dq, p_hat, motor_inertia, u_s) -> np.ndarray:
    """Elastic torque on the slow manifold, ``h_0`` of Liu & Huang 2018, Eq. (18).

    ``0 = -a_1 dq - a_2 G + B_2 u_0 + A_2 h_0`` solved for ``h_0``::

        h_0 = (M^-1 + J^-1)^-1 (M^-1 (C dq + G) + J^-1 u_s) = J (M + J)^-1 (C dq + G + M J^-1 u_s)

    with ``M, C, G`` of the model at ``p_hat`` (built from the regressor, so any
    linear-in-parameters arm works). Along an exactly tracked motion it equals the
    rigid inverse dynamics ``M ddq + C dq + G``.

    Parameters
    ----------
    rigid : RigidDynamics with ``regressor``
    q, dq : numpy.ndarray, shape (n,)
        Link position (rad) and velocity estimate (rad/s).
    p_hat : numpy.ndarray, shape (r,)
    motor_inertia : numpy.ndarray, shape (n,)
        Diagonal of J, kg m^2.
    u_s : numpy.ndarray, shape (n,)
        Slow control torque, N m.
    """
    n = q.size
    zero = np.zeros(n)
    g = rigid.regressor(q, zero, zero, zero) @ p_hat
    bias = rigid.regressor(q, dq, dq, zero) @ p_hat
    m = np.empty((n, n))
    for j in range(n):
        unit = np.zeros(n)
        unit[j] = 1.0
        m[:, j] = rigid.regressor(q, zero, zero, unit) @ p_hat - g
    return motor_inertia * np.linalg.solve(m + np.diag(motor_inertia),
                                           bias + m @ (u_s / motor_inertia))
