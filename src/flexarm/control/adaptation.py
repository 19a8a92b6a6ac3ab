"""Parameter adaptation with discontinuous projection onto a box.

Liu & Huang 2018, Eq. (48), after Hong & Yao (2007): each estimate ``p_hat_i``
follows the raw adaptation rate ``Omega_i`` except where that would leave the
box ``[p_i^-, p_i^+]``::

    [proj(Omega)]_i = 0          if p_hat_i >= p_i^+ and Omega_i > 0
                      0          if p_hat_i <= p_i^- and Omega_i < 0
                      Omega_i    otherwise

In discrete time (one explicit step per sample) the step can overshoot a bound
by one increment, so :meth:`ProjectionAdaptation.step` clips the result to the
box: the estimate never leaves it, and inside the box it is the Euler step of the
continuous law.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexarm.errors import ParameterError, ShapeError


@dataclass(frozen=True)
class ProjectionAdaptation:
    """Box-projected gradient adaptation ``dP_hat/dt = proj(Gamma^-1 phi)``.

    Parameters
    ----------
    lower, upper : array_like, shape (r,)
        Box bounds ``P^-`` and ``P^+`` of the parameter vector (units of the parameters).
    gamma : array_like, shape (r,) or scalar
        Diagonal of ``Gamma``; the rate is ``Gamma^-1 phi`` (Liu & Huang 2018, Eq. (49)).
        Positive.

    Examples
    --------
    >>> ad = ProjectionAdaptation(lower=[0.0], upper=[1.0], gamma=1.0)
    >>> ad.rate(np.array([1.0]), np.array([2.0]))   # at the upper bound, pushing out
    array([0.])
    >>> ad.step(np.array([0.9]), np.array([2.0]), 0.1)  # clipped to the box
    array([1.])
    """

    lower: np.ndarray
    upper: np.ndarray
    gamma: np.ndarray

    def __post_init__(self):
        lower = np.atleast_1d(np.asarray(self.lower, float))
        upper = np.atleast_1d(np.asarray(self.upper, float))
        if lower.shape != upper.shape or lower.ndim != 1:
            raise ShapeError(
                f"projection bounds: lower {lower.shape} and upper {upper.shape} must be "
                "1-D of equal length"
            )
        bad = np.flatnonzero(~(lower < upper))
        if bad.size:
            i = int(bad[0])
            raise ParameterError(
                f"projection bounds: need lower < upper for every parameter, "
                f"parameter {i} has lower={lower[i]}, upper={upper[i]}"
            )
        gamma = np.broadcast_to(np.asarray(self.gamma, float), lower.shape).copy()
        if not np.all(np.isfinite(gamma) & (gamma > 0)):
            raise ParameterError(f"gamma: must be positive, got {gamma.tolist()}")
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)
        object.__setattr__(self, "gamma", gamma)
        object.__setattr__(self, "_inv_gamma", 1.0 / gamma)

    @property
    def size(self) -> int:
        """Number of adapted parameters r."""
        return self.lower.size

    def check_inside(self, name: str, p_hat) -> np.ndarray:
        """Return ``p_hat`` as an array, or raise naming the parameter outside the box."""
        p_hat = np.atleast_1d(np.asarray(p_hat, float))
        if p_hat.shape != self.lower.shape:
            raise ShapeError(f"{name}: expected shape {self.lower.shape}, got {p_hat.shape}")
        out = np.flatnonzero((p_hat < self.lower) | (p_hat > self.upper))
        if out.size:
            i = int(out[0])
            raise ParameterError(
                f"{name}[{i}] = {p_hat[i]} is outside the projection box "
                f"[{self.lower[i]}, {self.upper[i]}]"
            )
        return p_hat

    def rate(self, p_hat: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """``proj(Gamma^-1 phi)`` at the estimate ``p_hat`` (Liu & Huang 2018, Eq. (48)).

        Parameters
        ----------
        p_hat : numpy.ndarray, shape (r,)
            Current estimate.
        phi : numpy.ndarray, shape (r,)
            Unscaled rate, e.g. ``Y_1^T (xi + eps Sat(e, K_e))`` of Eq. (49).
        """
        omega = self._inv_gamma * phi
        blocked = ((p_hat >= self.upper) & (omega > 0)) | ((p_hat <= self.lower) & (omega < 0))
        return np.where(blocked, 0.0, omega)

    def step(self, p_hat: np.ndarray, phi: np.ndarray, dt_s: float) -> np.ndarray:
        """Estimate after one explicit step of length ``dt_s``, clipped to the box.

        For ``p_hat`` in the box this equals ``clip(p_hat + dt proj(Gamma^-1 phi))``: where
        :meth:`rate` blocks an entry at a bound, the unprojected step would leave the box
        through that bound and the clip puts it back on it. So one clip does both.
        """
        # np.minimum/np.maximum: np.clip costs several times more on small arrays
        return np.minimum(np.maximum(p_hat + dt_s * (self._inv_gamma * phi), self.lower),
                          self.upper)
