"""ZYX Euler angles ``phi = [varphi, vartheta, psi]``: ``R = Rz(varphi) Ry(vartheta) Rx(psi)``.

The orientation part of a spatial path is given in these angles. The
Euler-rate matrix ``T`` maps angle rates to the angular velocity in the base
frame, ``omega = T(phi) dphi``; it is regular at phi = 0, which the local
orientation error of Caccavale et al. (1998) needs.

Note (Bischof et al. 2017, eq. (A.2)): the paper says ZYX but prints the ZYZ
rate matrix, which is singular at the identity; ZYX is used throughout here.

The functions are compiled with numba (they sit in the control loop); they take
and return float arrays.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def rotation_matrix(phi):
    """Rotation matrix (3, 3) of ZYX Euler angles ``phi`` (3,), rad."""
    ca, sa = np.cos(phi[0]), np.sin(phi[0])
    cb, sb = np.cos(phi[1]), np.sin(phi[1])
    cc, sc = np.cos(phi[2]), np.sin(phi[2])
    R = np.empty((3, 3))
    R[0, 0], R[0, 1], R[0, 2] = ca * cb, ca * sb * sc - sa * cc, ca * sb * cc + sa * sc
    R[1, 0], R[1, 1], R[1, 2] = sa * cb, sa * sb * sc + ca * cc, sa * sb * cc - ca * sc
    R[2, 0], R[2, 1], R[2, 2] = -sb, cb * sc, cb * cc
    return R


@numba.njit(cache=True)
def euler_angles(R):
    """ZYX Euler angles (3,) of a rotation matrix, rad, with vartheta in [-pi/2, pi/2]."""
    out = np.empty(3)
    out[0] = np.arctan2(R[1, 0], R[0, 0])
    out[1] = np.arctan2(-R[2, 0], np.sqrt(R[0, 0] ** 2 + R[1, 0] ** 2))
    out[2] = np.arctan2(R[2, 1], R[2, 2])
    return out


@numba.njit(cache=True)
def rate_matrix(phi):
    """Euler-rate matrix T(phi) (3, 3) with omega = T(phi) dphi (base frame)."""
    ca, sa = np.cos(phi[0]), np.sin(phi[0])
    cb, sb = np.cos(phi[1]), np.sin(phi[1])
    T = np.zeros((3, 3))
    T[0, 1], T[0, 2] = -sa, ca * cb
    T[1, 1], T[1, 2] = ca, sa * cb
    T[2, 0], T[2, 2] = 1.0, -sb
    return T


@numba.njit(cache=True)
def rate_matrix_derivative(phi, dphi):
    """Time derivative dT/dt (3, 3) along angle rates ``dphi``."""
    ca, sa = np.cos(phi[0]), np.sin(phi[0])
    cb, sb = np.cos(phi[1]), np.sin(phi[1])
    da, db = dphi[0], dphi[1]
    dT = np.zeros((3, 3))
    dT[0, 1], dT[0, 2] = -ca * da, -sa * cb * da - ca * sb * db
    dT[1, 1], dT[1, 2] = -sa * da, ca * cb * da - sa * sb * db
    dT[2, 2] = -cb * db
    return dT


@numba.njit(cache=True)
def skew(w):
    """Cross-product matrix S(w) (3, 3): S(w) v = w x v."""
    S = np.zeros((3, 3))
    S[0, 1], S[0, 2], S[1, 2] = -w[2], w[1], -w[0]
    S[1, 0], S[2, 0], S[2, 1] = w[2], -w[1], w[0]
    return S
