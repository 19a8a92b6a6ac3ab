"""Truncated Taylor series arithmetic (Taylor-mode automatic differentiation).

A *jet* of order K is an array ``c`` of shape (K + 1, ...) holding the
normalized Taylor coefficients of a function of time at t0,
``x(t0 + h) = sum_k c[k] h^k``, so ``d^k x / dt^k (t0) = k! c[k]``. Arithmetic on
jets propagates exact derivatives (to rounding) without finite differences or
symbolic expressions; :func:`ode_jet` builds the jet of an ODE solution from
its right-hand side (the Taylor method), which gives the time derivatives of a
closed loop's outputs up to any order.

All functions accept jets whose trailing dimensions broadcast.

Examples
--------
>>> t = variable(0.5, 1.0, order=3)       # the jet of t itself at t0 = 0.5
>>> s, c = sin_cos(t)
>>> np.allclose(derivatives(s), [np.sin(0.5), np.cos(0.5), -np.sin(0.5), -np.cos(0.5)])
True
"""

from __future__ import annotations

import functools
from math import factorial

import numpy as np


def constant(value, order: int) -> np.ndarray:
    """Jet of a constant."""
    v = np.asarray(value, float)
    out = np.zeros((order + 1,) + v.shape)
    out[0] = v
    return out


def variable(value, rate, order: int) -> np.ndarray:
    """Jet of ``value + rate (t - t0)``."""
    out = constant(value, order)
    if order >= 1:
        out[1] = rate
    return out


def derivatives(a: np.ndarray) -> np.ndarray:
    """Time derivatives ``k! a[k]``, same shape."""
    scale = np.array([factorial(k) for k in range(a.shape[0])], float)
    return a * scale.reshape((-1,) + (1,) * (a.ndim - 1))


@functools.cache
def _cauchy(K: int) -> np.ndarray:
    """C[k, j, l] = 1 where j + l = k: the Cauchy product as a tensor."""
    C = np.zeros((K, K, K))
    for k in range(K):
        for j in range(k + 1):
            C[k, j, k - j] = 1.0
    return C


def mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Product of two jets (Cauchy product c_k = sum_j a_j b_(k-j)), element-wise in the
    trailing dimensions (broadcast)."""
    K = min(a.shape[0], b.shape[0])
    return np.einsum("kjl,j...,l...->k...", _cauchy(K), a[:K], b[:K])


def matmul(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Matrix product of jets: ``A[k]`` (p, q) matrices, ``B[k]`` (q, r) matrices or (q,) vectors."""
    K = min(A.shape[0], B.shape[0])
    rule = "kjl,jab,lb->ka" if B.ndim == 2 else "kjl,jab,lbc->kac"
    return np.einsum(rule, _cauchy(K), A[:K], B[:K])


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Inner product over the last axis of two vector jets, shape (K + 1, ...)."""
    return np.sum(mul(a, b), axis=-1)


def solve(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Jet of ``A(t)^-1 b(t)`` (A: (K+1, n, n), b: (K+1, n))."""
    K = min(A.shape[0], b.shape[0])
    A0 = A[0]
    out = np.zeros((K,) + b.shape[1:])
    for k in range(K):
        rhs = b[k].copy()
        for j in range(1, k + 1):
            rhs -= A[j] @ out[k - j]
        out[k] = np.linalg.solve(A0, rhs)
    return out


def reciprocal(a: np.ndarray) -> np.ndarray:
    """Jet of ``1 / a``."""
    out = np.zeros_like(a)
    out[0] = 1.0 / a[0]
    for k in range(1, a.shape[0]):
        acc = np.zeros_like(a[0])
        for j in range(1, k + 1):
            acc += a[j] * out[k - j]
        out[k] = -acc / a[0]
    return out


def sqrt(a: np.ndarray) -> np.ndarray:
    """Jet of ``sqrt(a)`` (a[0] > 0)."""
    out = np.zeros_like(a)
    out[0] = np.sqrt(a[0])
    for k in range(1, a.shape[0]):
        acc = a[k].copy()
        for j in range(1, k):
            acc -= out[j] * out[k - j]
        out[k] = acc / (2.0 * out[0])
    return out


def sin_cos(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Jets of ``sin(a)`` and ``cos(a)`` (from s' = c a', c' = -s a')."""
    s, c = np.zeros_like(a), np.zeros_like(a)
    s[0], c[0] = np.sin(a[0]), np.cos(a[0])
    for k in range(1, a.shape[0]):
        ds, dc = np.zeros_like(a[0]), np.zeros_like(a[0])
        for j in range(1, k + 1):
            ds += j * a[j] * c[k - j]
            dc -= j * a[j] * s[k - j]
        s[k], c[k] = ds / k, dc / k
    return s, c


def differentiate(a: np.ndarray) -> np.ndarray:
    """Jet of da/dt (one order less)."""
    k = np.arange(1, a.shape[0], dtype=float).reshape((-1,) + (1,) * (a.ndim - 1))
    return a[1:] * k


def compose(taylor: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Jet of ``f(a(t))`` from the derivatives of f at a[0].

    ``taylor[m]`` is ``d^m f / da^m`` at ``a[0]`` (shape (M + 1, ...) with M >= order of a);
    ``a`` is a scalar jet (shape (K + 1,)).
    """
    K = a.shape[0]
    delta = a.copy()
    delta[0] = 0.0
    out = np.zeros((K,) + taylor.shape[1:])
    out[0] = taylor[0]
    power = constant(1.0, K - 1)
    for m in range(1, K):
        power = mul(power, delta)  # delta^m: zero below order m
        out += np.multiply.outer(power, taylor[m] / factorial(m))
    return out


def ode_jet(f, x0: np.ndarray, order: int) -> np.ndarray:
    """Jet of the solution of ``dx/dt = f(x)`` through ``x0`` (Taylor method).

    ``f`` maps a state jet of order k to the jet of dx/dt (order >= k); order by order,
    x[k + 1] = f(x)[k] / (k + 1).
    """
    x = constant(x0, order)
    for k in range(order):
        fx = f(x[: k + 1])
        x[k + 1] = fx[k] / (k + 1)
    return x
