"""Registered joint references for scenarios."""

from __future__ import annotations

from flexarm.paths.references import Constant, PolynomialRestToRest, Sinusoid
from flexarm.registry import register_reference


@register_reference("sinusoid", "offset + amplitude sin(omega t + phase), per joint")
def sinusoid(amplitude: list[float], omega_rad_s: float | list[float],
             phase_rad: float | list[float] = 0.0, offset: float | list[float] = 0.0) -> Sinusoid:
    return Sinusoid(amplitude, omega_rad_s, phase_rad, offset)


@register_reference("constant", "set point q_d(t) = value")
def constant(value: list[float]) -> Constant:
    return Constant(value)


@register_reference("rest_to_rest", "odd polynomial rest-to-rest motion, C^rest_order")
def rest_to_rest(q0: list[float], q1: list[float], duration_s: float, t0_s: float = 0.0,
                 rest_order: int = 3) -> PolynomialRestToRest:
    return PolynomialRestToRest(q0, q1, duration_s, t0_s, rest_order)
