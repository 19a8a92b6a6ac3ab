"""The flexible-link arm linearized about a terminal rest state (thesis 3.24).

Near ``q* = (theta*, p*)`` at rest the elastic rows of the linearized plant are
``M21 dtheta'' + M22 dp'' + P_ptheta dtheta + P_pp dp = 0``; the thesis' stabilizers
(:mod:`flexarm.control.stabilizer`) are designed on these blocks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexarm.errors import ParameterError


@dataclass(frozen=True)
class ElasticLinearization:
    """Blocks of the plant linearized about ``q* = (theta*, p*)`` at rest (thesis 3.24).

    Attributes
    ----------
    theta_star, p_star : ndarray
        Terminal joint angles (rad) and the static modal coordinates (m).
    M21, M22 : ndarray
        Mass-matrix blocks at q*, shapes (m, n) and (m, m).
    P_ptheta, P_pp : ndarray
        Potential Hessian blocks at q*, shapes (m, n) and (m, m).
    """

    theta_star: np.ndarray
    p_star: np.ndarray
    M21: np.ndarray
    M22: np.ndarray
    P_ptheta: np.ndarray
    P_pp: np.ndarray

    @classmethod
    def at(cls, arm, theta_star) -> ElasticLinearization:
        """Linearize ``arm`` (a :class:`~flexarm.models.flexible_link.FlexibleLinkArm`)."""
        n = arm.n
        if np.max(np.abs(arm.input_matrix[n:])) > 0:
            raise ParameterError(
                "stabilizer: the thesis' design assumes clamped modes (torques act on the joint "
                "coordinates only); this arm's modes have a root slope")
        theta_star = np.asarray(theta_star, float)
        p_star, _ = arm.equilibrium(theta_star)
        q = np.concatenate([theta_star, p_star])
        M = arm.mass_matrix(q)
        H = arm.potential_hessian(q)
        return cls(theta_star, p_star, M[n:, :n], M[n:, n:], H[n:, :n], H[n:, n:])

    @property
    def elastic_poles(self) -> np.ndarray:
        """Roots of ``det(M22 lam^2 + P_pp) = 0`` (purely imaginary pairs), rad/s."""
        w2 = np.linalg.eigvals(np.linalg.solve(self.M22, self.P_pp))
        w = np.sort(np.sqrt(np.abs(w2.real)))
        return np.concatenate([[1j * x, -1j * x] for x in w])

    def elastic_rows(self, joint_accel, joint_accel_input, theta_cols, p_cols):
        """Rows of ``dp''`` (3.25 / 4.17) over a stabilizer state of size N.

        Given the joint-law closed loop ``dtheta'' = joint_accel @ x + joint_accel_input @ w``
        (shapes (n, N), (n, n)) and where ``dtheta`` and ``dp`` sit in x (slices), returns
        ``(F_rows, E_rows)`` of shapes (m, N), (m, n):
        ``dp'' = -M22^-1 (M21 dtheta'' + P_ptheta dtheta + P_pp dp)``.
        """
        Minv = np.linalg.inv(self.M22)
        rows = -Minv @ self.M21 @ joint_accel
        rows[:, theta_cols] += -Minv @ self.P_ptheta
        rows[:, p_cols] += -Minv @ self.P_pp
        return rows, -Minv @ self.M21 @ joint_accel_input
