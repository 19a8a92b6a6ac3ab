"""Geometric paths, parallel-transport frame, projection and path coordinates."""

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from flexarm.errors import ParameterError, TrajectoryError, WorkspaceError
from flexarm.paths import euler_zyx
from flexarm.paths.frames import ParallelTransportFrame
from flexarm.paths.geometric import SplinePath, TrigonometricPath
from flexarm.paths.path_coordinates import PathCoordinates
from flexarm.paths.path_reference import CruiseProfile

TWO_PI = 2 * np.pi


def spec_path():
    """The analytic test path of the Bischof 2017 spec, section 8.3."""
    return TrigonometricPath(
        offset=[0.75, -0.12, 0.85, 0.30, 0.0, np.pi], slope=[0, 0.64, 0, -0.40, 0, -0.20],
        amplitude=[[0.16], [0], [0.15], [0], [0.10], [0]],
        omega=[[TWO_PI], [0], [np.pi], [0], [np.pi], [0]], phase=[[0]] * 6, domain=(-0.1, 1.1))


def helix(radius=0.3, pitch=0.2, turns=1.5):
    w = TWO_PI * turns
    return TrigonometricPath([0, 0, 0], [0, 0, pitch * turns], [[radius], [radius], [0]],
                             [[w], [w], [0]], [[np.pi / 2], [0], [0]], domain=(-0.1, 1.1))


def spline3d():
    rng = np.random.default_rng(3)
    pts = np.column_stack([np.linspace(0, 1, 7), 0.05 * rng.standard_normal(7),
                           0.05 * rng.standard_normal(7)])
    return SplinePath(pts, n_position=3, degree=7)


CURVES = {"spec": spec_path, "helix": helix, "spline": spline3d}


def fd(f, x, h=1e-5):
    return (f(x + h) - f(x - h)) / (2 * h)


@pytest.mark.parametrize("make", [spec_path, spline3d])
def test_derivatives_match_finite_differences(make):
    path = make()
    for lam in (0.1, 0.37, 0.8):
        d = path.evaluate(lam, 4)
        for k in range(4):
            num = fd(lambda v, k=k: path.evaluate(v, k)[k], lam, 1e-5)
            # central difference: error ~ h^2 |d^(k+3)| / 6; derivatives here are O(1e3)
            np.testing.assert_allclose(num, d[k + 1], atol=2e-5 * max(1.0, np.abs(d[k + 1]).max()))


def test_spline_interpolates_and_reports_smoothness():
    pts = np.array([[0, 0], [1, 0.5], [2, 0.2], [3, 1.0]], float)
    for degree in (5, 7):
        sp = SplinePath(pts, n_position=2, degree=degree)
        np.testing.assert_allclose(np.array([sp.evaluate(v)[0] for v in sp._spline.t[degree:-degree]]),
                                   pts, atol=1e-12)
        assert sp.smoothness == degree - 1
    with pytest.raises(TrajectoryError, match="only C4"):
        SplinePath(pts, n_position=2, degree=5).evaluate(0.5, 5)


def test_bad_paths_give_clear_errors():
    with pytest.raises(ParameterError, match="coincide"):
        SplinePath([[0, 0, 0], [0, 0, 0], [1, 0, 0]])
    with pytest.raises(ParameterError, match="odd degree"):
        SplinePath([[0, 0, 0], [1, 0, 0]], degree=4)
    with pytest.raises(TrajectoryError, match="outside the domain"):
        spec_path().evaluate(1.5)


@pytest.mark.parametrize("name", sorted(CURVES))
def test_frame_orthonormal_right_handed_and_parallel_transported(name):
    path = CURVES[name]()
    frame = ParallelTransportFrame(path)
    h = 1e-5
    for lam in np.linspace(-0.05, 1.05, 23):
        f = frame.at(lam)
        Q = f.basis
        np.testing.assert_allclose(Q.T @ Q, np.eye(3), atol=1e-10)
        assert np.linalg.det(Q) == pytest.approx(1.0, abs=1e-10)
        # parallel transport: d e_perp/d lam has no e_fork component (no twist about the tangent)
        de_perp = (frame.at(lam + h).normals[0] - frame.at(lam - h).normals[0]) / (2 * h)
        assert abs(de_perp @ f.normals[1]) < 1e-6 * max(1.0, np.linalg.norm(f.dtangent))
        # and it equals the ODE right-hand side -(e_perp . e_par') e_par
        tol = 2e-6 * max(1, np.abs(f.curvature).max())
        np.testing.assert_allclose(de_perp, -f.curvature[0] * f.tangent, atol=tol)


def test_helix_frame_against_analytic_transport():
    """On a helix the Bishop frame rotates against the Frenet frame at the torsion rate."""
    r, c, turns = 0.3, 0.2, 1.5
    path = helix(r, c, turns)
    frame = ParallelTransportFrame(path)
    # Frenet normal of the helix is -(cos, sin, 0); torsion tau = c_s / (r^2 + c_s^2), with
    # per-radian pitch c_s = c / (2 pi). Seen from the Bishop normal, the Frenet normal turns
    # by +tau per unit arc length, i.e. the Bishop normal's angle in the Frenet frame falls.
    w = TWO_PI * turns
    c_s = c / TWO_PI
    tau = c_s / (r**2 + c_s**2)
    speed = w * np.sqrt(r**2 + c_s**2)
    angles = []
    for lam in np.linspace(0, 1, 11):
        f = frame.at(lam)
        a = w * lam + np.pi / 2
        normal = -np.array([np.cos(a), np.sin(a), 0.0])
        binormal = np.cross(f.tangent, normal)
        angles.append(np.arctan2(f.normals[0] @ binormal, f.normals[0] @ normal))
    rate = np.diff(np.unwrap(angles)) / (0.1 * speed)
    np.testing.assert_allclose(rate, -tau, rtol=1e-6)


def test_spec_frame_check_values():
    """Spec 8.3 (prototype values, verified here): frames at lam = 0 and 0.020324."""
    frame = ParallelTransportFrame(spec_path())
    f0 = frame.at(0.0)
    np.testing.assert_allclose(f0.tangent, [0.78446, 0.49940, 0.36772], atol=1e-5)
    np.testing.assert_allclose(f0.normals[0], [-0.31019, -0.19747, 0.92994], atol=1e-5)
    f1 = frame.at(0.020324)
    np.testing.assert_allclose(f1.normals[0], [-0.31120, -0.19812, 0.92946], atol=1e-5)


@pytest.mark.parametrize("name", sorted(CURVES))
def test_projection_is_the_true_closest_point(name):
    path = CURVES[name]()
    coords = PathCoordinates(path)
    rng = np.random.default_rng(11)
    dense = np.linspace(*path.domain, 20001)
    pts = np.array([path.position(v)[0] for v in dense])
    for lam in rng.uniform(0.05, 0.95, 15):
        f = coords.frame.at(lam)
        radius = 0.6 / max(np.linalg.norm(f.dtangent) / f.speed, 1e-9)
        offset = min(0.05, radius) * rng.uniform(-1, 1, 2)
        y = f.sigma[0] + offset @ f.normals
        lam_star = coords.projection.project(y, lam + 0.01)
        # brute force: global minimum over a dense sampling, then a bounded scalar refinement
        i = int(np.argmin(np.sum((pts - y) ** 2, axis=1)))
        ref = minimize_scalar(lambda v, y=y: np.sum((y - path.position(v)[0]) ** 2),
                              bounds=(dense[max(i - 1, 0)], dense[min(i + 1, dense.size - 1)]),
                              method="bounded", options={"xatol": 1e-12}).x
        d_star = np.linalg.norm(y - path.position(lam_star)[0])
        assert d_star <= np.sqrt(np.min(np.sum((pts - y) ** 2, axis=1))) + 1e-12
        assert lam_star == pytest.approx(ref, abs=1e-7)
        s = path.position(lam_star, 1)
        assert abs(s[1] @ (y - s[0])) < 1e-12


def test_projection_rate_matches_numerical_derivative():
    path = spec_path()
    coords = PathCoordinates(path)
    f = coords.frame.at(0.3)
    p0 = f.sigma[0] + 0.02 * f.normals[0] - 0.03 * f.normals[1]
    v = np.array([0.2, -0.1, 0.3])
    y = lambda t: p0 + v * t + 0.5 * np.array([1.0, 2.0, -1.0]) * t**2  # noqa: E731
    dy0 = v
    point = coords.evaluate(y(0.0), dy0, 0.3)
    h = 1e-6
    lam_p = coords.projection.project(y(h), 0.3)
    lam_m = coords.projection.project(y(-h), 0.3)
    assert point.lam_dot == pytest.approx((lam_p - lam_m) / (2 * h), rel=1e-7)
    # eta_dot = beta e_par^T y_dot and xi_dot = e_n^T y_dot (9)
    eta = lambda t: coords.arc_length(coords.projection.project(y(t), 0.3))  # noqa: E731
    assert point.eta_dot == pytest.approx((eta(h) - eta(-h)) / (2 * h), rel=1e-6)
    xi = lambda t: coords.evaluate(y(t), dy0, 0.3).xi  # noqa: E731
    np.testing.assert_allclose(point.xi_dot, (xi(h) - xi(-h)) / (2 * h), rtol=1e-6, atol=1e-9)


def test_drift_matches_derivative_of_rates():
    """d/dt [eta_dot, xi_dot] = E y_ddot + drift along a smooth point trajectory."""
    path = spec_path()
    coords = PathCoordinates(path)
    f = coords.frame.at(0.6)
    p0 = f.sigma[0] - 0.01 * f.normals[0] + 0.02 * f.normals[1]
    v, a = np.array([0.1, 0.4, -0.2]), np.array([0.5, -1.0, 2.0])
    y = lambda t: p0 + v * t + 0.5 * a * t**2  # noqa: E731
    dy = lambda t: v + a * t  # noqa: E731

    def rates(t):
        pt = coords.evaluate(y(t), dy(t), 0.6)
        return np.concatenate([[pt.eta_dot], pt.xi_dot])

    point = coords.evaluate(y(0.0), dy(0.0), 0.6)
    h = 1e-5
    numeric = (rates(h) - rates(-h)) / (2 * h)
    # here the trajectory's own acceleration is a; at ddq = 0 it would be J_dot dq
    predicted = point.E @ a + coords.drift(point, np.zeros(3))
    np.testing.assert_allclose(predicted, numeric, rtol=1e-6, atol=1e-7)


def test_feasible_neighbourhood_check():
    path = spec_path()
    coords = PathCoordinates(path)
    f = coords.frame.at(0.25)  # maximum curvature, radius ~ 81 mm
    curv_dir = f.dtangent / np.linalg.norm(f.dtangent)
    radius = f.speed / np.linalg.norm(f.dtangent)
    assert 0.07 < radius < 0.09
    inside = f.sigma[0] + 0.5 * radius * curv_dir
    assert coords.projection.project(inside, 0.25) == pytest.approx(0.25, abs=2e-3)
    with pytest.raises(WorkspaceError, match="feasible neighbourhood"):
        coords.projection.check(f.sigma[0] + 0.99 * radius * curv_dir, 0.25)


def test_arc_length_and_inverse():
    path = spec_path()
    coords = PathCoordinates(path)
    # spec 8.3: total length 0.99596 m, eta = 0.026 m at lam = 0.020324, 0.954 m at 0.967104
    assert coords.length == pytest.approx(0.99596, abs=1e-5)
    assert coords.parameter_at(0.026) == pytest.approx(0.020324, abs=1e-6)
    assert coords.parameter_at(0.954) == pytest.approx(0.967104, abs=1e-6)
    # against adaptive quadrature
    from scipy.integrate import quad
    s_ref = quad(lambda v: np.linalg.norm(path.position(v, 1)[1]), 0.0, 0.7, epsabs=1e-13)[0]
    assert coords.arc_length(0.7) == pytest.approx(s_ref, abs=1e-10)
    for s in (0.1, 0.5, 0.9):
        assert coords.arc_length(coords.parameter_at(s)) == pytest.approx(s, abs=1e-12)


def test_planar_path_coordinates():
    circle = TrigonometricPath([0, 0], [0, 0], [[0.5], [0.5]], [[TWO_PI], [TWO_PI]],
                               [[np.pi / 2], [0]], n_position=2, domain=(-0.1, 1.1))
    coords = PathCoordinates(circle)
    lam = 0.3
    a = TWO_PI * lam
    y = 0.45 * np.array([np.cos(a), np.sin(a)])  # 5 cm inside the circle
    pt = coords.evaluate(y, np.zeros(2), lam + 0.01)
    assert pt.lam == pytest.approx(lam, abs=1e-12)
    assert abs(pt.xi[0]) == pytest.approx(0.05, abs=1e-12)
    assert pt.alpha == pytest.approx(0.1, abs=1e-10)  # distance / radius toward the centre
    assert pt.eta == pytest.approx(0.5 * a, abs=1e-9)


def test_euler_zyx_rates_and_roundtrip():
    rng = np.random.default_rng(2)
    for _ in range(5):
        phi = rng.uniform([-3, -1.2, -3], [3, 1.2, 3])
        dphi = rng.standard_normal(3)
        R = euler_zyx.rotation_matrix(phi)
        np.testing.assert_allclose(euler_zyx.euler_angles(R), phi, atol=1e-12)
        h = 1e-6
        dR = (euler_zyx.rotation_matrix(phi + h * dphi) - euler_zyx.rotation_matrix(phi - h * dphi)) / (2 * h)
        W = dR @ R.T
        omega = np.array([W[2, 1], W[0, 2], W[1, 0]])
        np.testing.assert_allclose(euler_zyx.rate_matrix(phi) @ dphi, omega, atol=1e-8)
        dT = (euler_zyx.rate_matrix(phi + h * dphi) - euler_zyx.rate_matrix(phi - h * dphi)) / (2 * h)
        np.testing.assert_allclose(euler_zyx.rate_matrix_derivative(phi, dphi), dT, atol=1e-8)


def test_cruise_profile():
    r = CruiseProfile(0.026, 0.954, 0.3, 0.5)
    assert r.duration_s == pytest.approx(0.928 / 0.3 + 0.5)
    assert float(r(0.0)[0]) == 0.026 and float(r(10.0)[0]) == pytest.approx(0.954)
    assert r.evaluate(1.5, 1)[1, 0] == pytest.approx(0.3)
    for t in (0.2, 0.45, 3.3, r.duration_s - 1e-3):
        d = r.evaluate(t, 3)
        for k in range(3):
            num = fd(lambda v, k=k: r.evaluate(v, k)[k, 0], t, 1e-6)
            assert num == pytest.approx(d[k + 1, 0], rel=1e-5, abs=1e-5)
    # C3 at the ramp junctions: the 3rd derivative is continuous
    for tj in (0.5, 0.5 + r.cruise_s):
        lo, hi = r.evaluate(tj - 1e-9, 3)[3, 0], r.evaluate(tj + 1e-9, 3)[3, 0]
        assert abs(lo - hi) < 1e-5
    with pytest.raises(ParameterError, match="too long"):
        CruiseProfile(0.0, 0.1, 0.3, 1.0)
