"""Actuator limits."""

from __future__ import annotations

import numpy as np

from flexarm.errors import ParameterError


class TorqueLimits:
    """Symmetric saturation ``|u_i| <= limit_i`` (None: unlimited)."""

    def __init__(self, limit=None, n=None):
        if limit is None:
            self.limit = None
            return
        lim = np.asarray(limit, float)
        if n is not None:
            lim = np.broadcast_to(lim, (n,)).copy() if lim.ndim == 0 else lim
            if lim.shape != (n,):
                raise ParameterError(f"actuators.torque_limit: expected {n} values, got {lim.shape}")
        if np.any(lim <= 0) or np.any(np.isnan(lim)):
            raise ParameterError(f"actuators.torque_limit: must be positive, got {lim}")
        self.limit = lim

    def apply(self, u):
        if self.limit is None:
            return u
        return np.clip(u, -self.limit, self.limit)
