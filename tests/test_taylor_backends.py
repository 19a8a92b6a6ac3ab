"""The jet backends (NumPy reference :mod:`flexarm.taylor`, numba :mod:`flexarm.taylor_compiled`)
equal each other, an independent implementation, and finite differences on random jets."""

from math import factorial

import numpy as np
import pytest

from flexarm import taylor, taylor_compiled

ORDER = 7


def random_jets(seed, count=2):
    rng = np.random.default_rng(seed)
    return [rng.normal(size=ORDER + 1) / np.arange(1, ORDER + 2) for _ in range(count)]


def series(c, t):
    """The polynomial sum_k c_k t^k (t may be complex)."""
    return np.polyval(c[::-1], t)


def cauchy_coefficients(f, order, radius=0.5, n=128):
    """Taylor coefficients of an analytic f at 0 from its values on a circle (Cauchy's integral
    by the FFT: exact to rounding for entire functions), an implementation independent of jets."""
    z = radius * np.exp(2j * np.pi * np.arange(n) / n)
    return (np.fft.fft(f(z)) / n)[: order + 1].real / radius ** np.arange(order + 1)


def central_derivatives(f, h=1e-3):
    """f'(0), f''(0) by central differences (errors O(h^2))."""
    return np.array([(f(h) - f(-h)) / (2 * h), (f(h) - 2 * f(0.0) + f(-h)) / h**2])


@pytest.mark.parametrize("seed", range(5))
def test_mul_backends_agree_and_match_polynomial_products(seed):
    a, b = random_jets(seed)
    ref = taylor.mul(a, b)
    np.testing.assert_allclose(taylor_compiled.mul(a, b), ref, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(ref, np.convolve(a, b)[: ORDER + 1], rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(taylor_compiled.mul(a[:4], b), ref[:4], rtol=1e-14, atol=1e-15)
    fd = central_derivatives(lambda t: series(a, t) * series(b, t))
    np.testing.assert_allclose(fd, taylor.derivatives(ref)[1:3], rtol=1e-5)


@pytest.mark.parametrize("seed", range(5))
def test_sin_cos_backends_agree_and_match_cauchy_and_finite_differences(seed):
    (a,) = random_jets(seed, 1)
    s, c = taylor.sin_cos(a)
    s2, c2 = taylor_compiled.sin_cos(a)
    np.testing.assert_allclose(s2, s, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(c2, c, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(s, cauchy_coefficients(lambda t: np.sin(series(a, t)), ORDER),
                               atol=1e-12)
    np.testing.assert_allclose(c, cauchy_coefficients(lambda t: np.cos(series(a, t)), ORDER),
                               atol=1e-12)
    fd = central_derivatives(lambda t: np.sin(series(a, t)))
    np.testing.assert_allclose(fd, taylor.derivatives(s)[1:3], rtol=1e-5, atol=1e-8)


@pytest.mark.parametrize("seed", range(3))
def test_differentiate_backends_agree_and_match_finite_differences(seed):
    (a,) = random_jets(seed, 1)
    d = taylor.differentiate(a)
    np.testing.assert_allclose(taylor_compiled.differentiate(a), d, rtol=1e-15)
    # the jet of da/dt holds a's derivatives shifted by one: k! d_k = (k+1)! a_(k+1)
    np.testing.assert_allclose(taylor.derivatives(d), taylor.derivatives(a)[1:], rtol=1e-14)
    fd = central_derivatives(lambda t: series(a, t))[0]
    assert fd == pytest.approx(d[0], rel=1e-5)
    assert factorial(2) * a[2] == pytest.approx(central_derivatives(lambda t: series(a, t))[1],
                                                rel=1e-5)


@pytest.mark.parametrize("seed", range(3))
def test_reciprocal_sqrt_backends_agree_and_match_cauchy(seed):
    (a,) = random_jets(seed, 1)
    a[0] = 1.5 + abs(a[0])  # away from 0: 1/a and sqrt(a) analytic on the Cauchy circle
    for name, f in (("reciprocal", lambda v: 1.0 / v), ("sqrt", np.sqrt)):
        ref = getattr(taylor, name)(a)
        np.testing.assert_allclose(getattr(taylor_compiled, name)(a), ref, rtol=1e-13, atol=1e-15)
        exact = cauchy_coefficients(lambda t, f=f: f(series(a, t)), ORDER, radius=0.3)
        np.testing.assert_allclose(ref, exact, atol=1e-11, err_msg=name)


def test_solve_backends_agree_and_invert_the_product():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(ORDER + 1, 3, 3)) + 4 * np.eye(3)
    b = rng.normal(size=(ORDER + 1, 3))
    x = taylor.solve(A, b)
    np.testing.assert_allclose(taylor_compiled.solve(A, b), x, rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(taylor.matmul(A, x), b, atol=1e-12)


def test_complete_model_kernels_equal_the_numpy_jets():
    """The compiled moment balance of the complete elastic-joint model (which uses the numba
    backend) against the same chain evaluated with the NumPy jets: the mass-matrix jet of a
    random joint motion."""
    from flexarm.models.elastic_joint_complete import PlanarElasticArmData, _mass_matrix_jet

    data = PlanarElasticArmData.deluca_2r()
    length, com, mass, inertia, rotor_mass, rotor_inertia, _ = data.chain_arrays()
    rng = np.random.default_rng(7)
    qc = rng.normal(size=(2, ORDER + 1)) / np.arange(1, ORDER + 2)
    B = _mass_matrix_jet(qc, length, com, mass, inertia, rotor_mass, rotor_inertia)
    # NumPy jets, first-axis layout: joint positions and centres of a planar 2R chain
    q = qc.T
    phi = np.cumsum(q, axis=1)
    s, c = taylor.sin_cos(phi)
    o1 = np.stack([length[0] * c[:, 0], length[0] * s[:, 0]], axis=-1)
    p0 = np.stack([com[0] * c[:, 0], com[0] * s[:, 0]], axis=-1)
    p1 = o1 + np.stack([com[1] * c[:, 1], com[1] * s[:, 1]], axis=-1)
    joints = [np.zeros_like(o1), o1]
    bodies = [(mass[0], inertia[0], p0, 0), (rotor_mass[1], rotor_inertia[1], o1, 0),
              (mass[1], inertia[1], p1, 1)]
    ref = np.zeros((ORDER + 1, 2, 2))
    for m, rot, p, link in bodies:
        for k in range(link + 1):
            for l in range(link + 1):
                ref[:, k, l] += m * taylor.dot(p - joints[k], p - joints[l])
                ref[0, k, l] += rot
    np.testing.assert_allclose(np.moveaxis(B, 2, 0), ref, rtol=1e-12, atol=1e-12)
