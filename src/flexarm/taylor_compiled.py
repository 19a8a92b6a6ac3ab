"""The numba backend of :mod:`flexarm.taylor`, for scalar jets (1-D coefficient arrays; a
vector or matrix jet is operated on component by component, order first).

Same names, layout and results as the NumPy reference (a jet ``c`` holds the normalized
Taylor coefficients ``c[k] = x^(k)(t0) / k!``); callable from compiled kernels such as the
complete elastic-joint model's moment balance (:mod:`flexarm.models.elastic_joint_complete`)
and the full-state path follower (:mod:`flexarm.control.path_following_full_state_compiled`).
``tests/test_taylor_backends.py`` holds the two equal to each other and to finite differences.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def mul(a, b):
    """Product of two jets (Cauchy product), order ``min(len(a), len(b)) - 1``."""
    K = min(a.shape[0], b.shape[0])
    out = np.zeros(K)
    for k in range(K):
        s = 0.0
        for j in range(k + 1):
            s += a[j] * b[k - j]
        out[k] = s
    return out


@numba.njit(cache=True)
def differentiate(a):
    """Jet of da/dt (one order less)."""
    out = np.empty(a.shape[0] - 1)
    for k in range(out.shape[0]):
        out[k] = (k + 1) * a[k + 1]
    return out


@numba.njit(cache=True)
def sin_cos(a):
    """Jets of ``sin(a)`` and ``cos(a)`` (from s' = c a', c' = -s a')."""
    K = a.shape[0]
    s = np.zeros(K)
    c = np.zeros(K)
    s[0] = np.sin(a[0])
    c[0] = np.cos(a[0])
    for k in range(1, K):
        ss = 0.0
        cc = 0.0
        for j in range(1, k + 1):
            ss += j * a[j] * c[k - j]
            cc += j * a[j] * s[k - j]
        s[k] = ss / k
        c[k] = -cc / k
    return s, c


@numba.njit(cache=True)
def reciprocal(a):
    """Jet of ``1 / a``."""
    out = np.zeros(a.shape[0])
    out[0] = 1.0 / a[0]
    for k in range(1, a.shape[0]):
        acc = 0.0
        for j in range(1, k + 1):
            acc += a[j] * out[k - j]
        out[k] = -acc / a[0]
    return out


@numba.njit(cache=True)
def sqrt(a):
    """Jet of ``sqrt(a)`` (a[0] > 0)."""
    out = np.zeros(a.shape[0])
    out[0] = np.sqrt(a[0])
    for k in range(1, a.shape[0]):
        acc = a[k]
        for j in range(1, k):
            acc -= out[j] * out[k - j]
        out[k] = acc / (2.0 * out[0])
    return out


@numba.njit(cache=True)
def solve(A, b):
    """Jet (K, n) of ``A(t)^-1 b(t)`` for a matrix jet A (K, n, n) and a vector jet b (K, n)."""
    K = min(A.shape[0], b.shape[0])
    out = np.zeros((K, b.shape[1]))
    for k in range(K):
        rhs = b[k].copy()
        for j in range(1, k + 1):
            rhs -= A[j] @ out[k - j]
        out[k] = np.linalg.solve(A[0], rhs)
    return out
