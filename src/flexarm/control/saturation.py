"""Smooth saturation functions ``Sat(x, Delta)`` (Liu & Huang 2018, section 4.2).

A saturation function maps each entry ``x_i`` to ``sat(x_i, sigma_i)``, where the
*saturation factor* ``sigma_i`` sets the slope at the origin and ``p`` bounds the
output (Liu & Huang 2018, Eq. (43))::

    Sat(x, Delta) = [sat(x_1, sigma_1), ..., sat(x_n, sigma_n)],  Delta = diag(sigma_i)

The study selects ``sat = arctan``; the sigma-dependence is not printed and is
read as ``sat(x, sigma) = arctan(sigma x)`` (spec R6), so that ``sigma`` is the slope
at the origin, as properties (iv)-(vi) require. Every kind below satisfies the
properties (i)-(vii) of section 4.2; ``tests/test_liu2018_saturation.py`` checks them.

=================  ==============================  ==========  =================
kind               sat(x, sigma)                   bound p     slope at 0
=================  ==============================  ==========  =================
``arctan``         arctan(sigma x)                 pi/2        sigma
``tanh``           tanh(sigma x)                   1           sigma
``algebraic``      sigma x / sqrt(1 + (sigma x)^2)  1           sigma
``arctan_div``     arctan(x / sigma)               pi/2        1 / sigma
=================  ==============================  ==========  =================

``arctan_div`` is the alternative reading of the study's notation (spec A1), kept
so that it can be compared; its slope is ``1/sigma``, so in properties (iv)-(vi)
the role of ``sigma`` is played by ``1/sigma``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexarm.errors import ParameterError

KINDS = ("arctan", "tanh", "algebraic", "arctan_div")

_BOUND = {"arctan": math.pi / 2, "tanh": 1.0, "algebraic": 1.0, "arctan_div": math.pi / 2}


@dataclass(frozen=True)
class SmoothSaturation:
    """A smooth, odd, strictly increasing, bounded function ``sat(x, sigma)``.

    Parameters
    ----------
    kind : {"arctan", "tanh", "algebraic", "arctan_div"}
        Shape of the function, see the module table. Default ``"arctan"`` (the study's).

    Examples
    --------
    >>> sat = SmoothSaturation("arctan")
    >>> float(sat.bound)
    1.5707963267948966
    >>> sat(np.array([0.0, 1.0, 1e9]), np.array([1.0, 1.0, 1.0])).round(4)
    array([0.    , 0.7854, 1.5708])
    """

    kind: str = "arctan"

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ParameterError(
                f"saturation kind: expected one of {', '.join(KINDS)}, got {self.kind!r}"
            )

    @property
    def bound(self) -> float:
        """The constant ``p`` of property (iii): ``|sat(x, sigma)| < p`` for all x.

        (In floating point tanh reaches 1.0 exactly for large arguments: ``<=`` there.)
        """
        return _BOUND[self.kind]

    def slope_factor(self, sigma):
        """Slope at the origin, ``d sat / dx (0, sigma)``: sigma, or 1/sigma for arctan_div."""
        sigma = np.asarray(sigma, float)
        return 1.0 / sigma if self.kind == "arctan_div" else sigma

    def __call__(self, x, sigma):
        """``Sat(x, diag(sigma))``, element-wise; ``x`` and ``sigma`` broadcast."""
        return self.with_slope(np.asarray(x, float), self.slope_factor(sigma))

    def with_slope(self, x: np.ndarray, slope: np.ndarray) -> np.ndarray:
        """``Sat`` with the slope at the origin ``slope = slope_factor(sigma)`` given.

        The hot path of controllers, which compute the slopes once.
        """
        s = slope * x
        if self.kind in ("arctan", "arctan_div"):
            return np.arctan(s)
        if self.kind == "tanh":
            return np.tanh(s)
        return s / np.sqrt(1.0 + s * s)

    def derivative(self, x, sigma):
        """``d sat(x_i, sigma_i) / d x_i``, element-wise (the diagonal of dSat/dx)."""
        c = self.slope_factor(sigma)
        s = c * np.asarray(x, float)
        if self.kind in ("arctan", "arctan_div"):
            return c / (1.0 + s * s)
        if self.kind == "tanh":
            z = np.exp(-2.0 * np.abs(s))  # sech^2 without overflow of cosh
            return 4.0 * c * z / (1.0 + z) ** 2
        return c / (1.0 + s * s) ** 1.5

    def integral(self, x, sigma):
        """``int_0^x sat(s, sigma) ds``, element-wise (the potential of property (vii))."""
        c = self.slope_factor(sigma)
        s = c * np.asarray(x, float)
        if self.kind in ("arctan", "arctan_div"):
            return (s * np.arctan(s) - 0.5 * np.log1p(s * s)) / c
        if self.kind == "tanh":
            # log(cosh(s)) written to stay finite for large |s|
            a = np.abs(s)
            return (a + np.log1p(np.exp(-2.0 * a)) - math.log(2.0)) / c
        return (np.sqrt(1.0 + s * s) - 1.0) / c
