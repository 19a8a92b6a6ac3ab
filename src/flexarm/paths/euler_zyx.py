"""ZYX Euler angles ``phi = [varphi, vartheta, psi]``: ``R = Rz(varphi) Ry(vartheta) Rx(psi)``.

The orientation part of a spatial path is given in these angles. The
Euler-rate matrix ``T`` maps angle rates to the angular velocity in the base
frame, ``omega = T(phi) dphi``; it is regular at phi = 0, which the local
orientation error of Caccavale et al. (1998) needs.

Note (Bischof et al. 2017, eq. (A.2)): the paper says ZYX but prints the ZYZ
rate matrix, which is singular at the identity; ZYX is used throughout here.
"""

from __future__ import annotations

import numpy as np


def rotation_matrix(phi) -> np.ndarray:
    """Rotation matrix (3, 3) of ZYX Euler angles ``phi`` (3,), rad."""
    a, b, c = phi
    ca, sa, cb, sb, cc, sc = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(c), np.sin(c)
    return np.array([
        [ca * cb, ca * sb * sc - sa * cc, ca * sb * cc + sa * sc],
        [sa * cb, sa * sb * sc + ca * cc, sa * sb * cc - ca * sc],
        [-sb, cb * sc, cb * cc],
    ])


def euler_angles(R) -> np.ndarray:
    """ZYX Euler angles (3,) of a rotation matrix, rad, with vartheta in [-pi/2, pi/2]."""
    return np.array([
        np.arctan2(R[1, 0], R[0, 0]),
        np.arctan2(-R[2, 0], np.hypot(R[0, 0], R[1, 0])),
        np.arctan2(R[2, 1], R[2, 2]),
    ])


def rate_matrix(phi) -> np.ndarray:
    """Euler-rate matrix T(phi) (3, 3) with omega = T(phi) dphi (base frame)."""
    a, b = phi[0], phi[1]
    ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    return np.array([[0.0, -sa, ca * cb], [0.0, ca, sa * cb], [1.0, 0.0, -sb]])


def rate_matrix_derivative(phi, dphi) -> np.ndarray:
    """Time derivative dT/dt (3, 3) along angle rates ``dphi``."""
    a, b = phi[0], phi[1]
    da, db = dphi[0], dphi[1]
    ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    return np.array([
        [0.0, -ca * da, -sa * cb * da - ca * sb * db],
        [0.0, -sa * da, ca * cb * da - sa * sb * db],
        [0.0, 0.0, -cb * db],
    ])


def skew(w) -> np.ndarray:
    """Cross-product matrix S(w) (3, 3): S(w) v = w x v."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
