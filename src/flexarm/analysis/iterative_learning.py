"""Iterative learning of the tip-tracking feedforward, trial by trial (the learning variant of Method B).

A trial driver (it runs the simulator), so it lives above ``sim/``.

Trial k applies ``tau^(k)`` open loop on the window from rest, measures the tip error
``e^(k) = y_d - y^(k)`` and updates (spec ``deluca1998-flexible-link-tip-tracking.md`` Sect. 2.4)::

    tau^(k+1) = tau^(k) + gamma * Gamma[e^(k)]

where ``Gamma`` is the non-causal bounded inverse of the *linearised* nominal arm applied to the
error: a whole trial is available before the update, so the pre-actuation costs nothing. On an
exact linear plant the error contracts by ``1 - gamma`` per trial and the torque converges to
the bounded inverse. On a mismatched plant the fixed point is the plant's own bounded inverse,
but convergence of these open-loop trials is not guaranteed: on the nonlinear FLEXARM with a
10 % EI/density error the error does not contract monotonically at ``gamma = 0.5``
(``docs/studies/deluca1998_flexible.md``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from flexarm.control.stable_inversion import BoundedInverse, StateTrajectory, sample_reference
from flexarm.control.state_trajectory_regulator import StateTrajectoryRegulator
from flexarm.errors import ParameterError
from flexarm.models.flexible_forearm import LinearizedArm
from flexarm.sim import simulate


@dataclass
class LearningHistory:
    """Torque and error of every trial; ``error_norm[k] = max |e^(k)|`` (rad)."""

    tau: list = field(default_factory=list)
    error_norm: list = field(default_factory=list)

    @property
    def contraction(self) -> np.ndarray:
        e = np.asarray(self.error_norm)
        return e[1:] / e[:-1]


class IterativeLearningTipController:
    """Learns the feedforward torque that makes the plant's tip follow ``y_d`` over repeated trials.

    Parameters
    ----------
    nominal : FlexibleArmPlant
        Model whose linearisation at the mean desired configuration gives ``Gamma``.
    period_s : float
        Sample period of the trials and of the learned torque, s.
    gain : float
        Learning gain gamma in (0, 1] (spec default 0.5).
    """

    def __init__(self, nominal, period_s: float, gain: float = 0.5):
        if not 0.0 < gain <= 1.0:
            raise ParameterError(f"gain: learning gain must lie in (0, 1], got {gain}")
        self.nominal, self.period_s, self.gain = nominal, float(period_s), float(gain)
        self.history = LearningHistory()

    def learn(self, plant, reference, duration_s: float, trials: int,
              start: str = "model") -> StateTrajectory:
        """Run ``trials`` open-loop trials of ``duration_s`` on ``plant``; returns the learned torque.

        The first trial applies the nominal bounded inverse (``start="model"``, Method B on the
        nominal model) or zero torque (``start="zero"``). Every trial starts at t = 0 from rest at the
        reference's initial tip angles; the error rates come from central differences on the
        sample grid. The returned trajectory holds the grid, ``y_d`` and the torque of the next
        trial (its state fields are the rigid-equivalent ``theta = y_d``, ``delta = 0``).
        """
        if trials < 1:
            raise ParameterError(f"trials: must be at least 1, got {trials}")
        if start not in ("model", "zero"):
            raise ParameterError(f"start: expected 'model' or 'zero', got {start!r}")
        n, m, dt = self.nominal.n_joints, self.nominal.n_modes, self.period_s
        t = dt * np.arange(int(round(duration_s / dt)) + 1)
        yd = sample_reference(reference, t)
        zeros_m = np.zeros((t.size, m))
        table = StateTrajectory(t=t, theta=yd[:, 0], dtheta=yd[:, 1], ddtheta=yd[:, 2], delta=zeros_m,
                                ddelta=zeros_m, dddelta=zeros_m, tau=np.zeros((t.size, n)), y_d=yd,
                                method="learned")
        if start == "model":
            table = replace(table, tau=BoundedInverse(self.nominal).solve(yd, 0.0, t[-1], dt).tau)
        gamma = BoundedInverse(LinearizedArm(self.nominal, np.r_[yd[:, 0].mean(axis=0), np.zeros(m)]),
                               tail_tol=None)
        x0 = plant.initial_state(theta=yd[0, 0])
        no_feedback = np.zeros((n, 2 * (n + m)))
        self.history = LearningHistory()
        for _ in range(trials):
            ff = StateTrajectoryRegulator(self.nominal, dt, trajectory=table, gain=no_feedback,
                                          feedback=False)
            res = simulate(plant, ff, reference, t[-1] + dt, x0, tracked_output="tip")
            e = yd[:, 0] - res["tip"]
            self.history.tau.append(table.tau)
            self.history.error_norm.append(float(np.abs(e).max()))
            de = np.gradient(e, dt, axis=0)
            dde = np.gradient(de, dt, axis=0)
            correction = gamma.solve(np.stack([e, de, dde], axis=1), 0.0, t[-1], dt).tau
            table = replace(table, tau=table.tau + self.gain * correction)
        return table
