"""Thesis VSC/UBC: command generators, Lyapunov weights, stabilizer design and its linear model.

The stabilizer models (3.26) and (4.18) are checked against an independent numerical
linearization of the continuous-time closed loop (nominal plant + law + stabilizer).
"""

import numpy as np
import pytest

from flexarm.analysis.closed_loop import terminal_closed_loop
from flexarm.control.stabilizer import (
    PolePlacementStabilizer,
    SwitchingLogic,
    lyapunov_weights,
)
from flexarm.control.ultimate_boundedness import thesis_ubc
from flexarm.control.variable_structure import (
    DiscreteVariableStructureControl,
    thesis_vsc,
)
from flexarm.errors import ParameterError
from flexarm.models.flexible_link_library import thesis_two_link_flexible
from flexarm.models.flexible_link_linearization import ElasticLinearization
from flexarm.paths.command_generator import DiscreteCommandGenerator, ThirdOrderCommandGenerator
from flexarm.paths.references import Constant

THETA_STAR = np.deg2rad([100.0, 50.0])


def assert_same_spectrum(a, b, rtol=1e-6):
    """Every pole of ``b`` has its own pole of ``a`` within ``rtol * max|b|``."""
    a = list(np.asarray(a, complex))
    tol = rtol * np.max(np.abs(b))
    assert len(a) == len(b)
    for p in b:
        i = int(np.argmin([abs(p - q) for q in a]))
        assert abs(a.pop(i) - p) <= tol, f"pole {p} not matched"


@pytest.fixture(scope="module")
def arm():
    return thesis_two_link_flexible()


@pytest.fixture(scope="module")
def vsc(arm):
    return thesis_vsc(arm, 2e-4)


@pytest.fixture(scope="module")
def ubc(arm):
    return thesis_ubc(arm, 2e-4)


# ------------------------------------------------------------------ command generators
def test_third_order_generator_coefficients_poles_and_peak_rates():
    g = ThirdOrderCommandGenerator(np.deg2rad([100.0, 50.0, 140.0]))
    # spec 3.1: s^3 + 6 s^2 + 16.0024 s + 16.0048 (from lambda = 2, zeta = 0.707, w = lambda/zeta)
    np.testing.assert_allclose(g.coefficients, [6.0, 16.0024, 16.0048], atol=1e-4)
    t = np.linspace(0.0, 8.0, 8001)
    r = g.sample(t, 2)
    # spec C1 (recomputed): peak rates 83.17, 41.58, 116.4 deg/s; thesis 83.5, 42, 116
    np.testing.assert_allclose(np.rad2deg(r[:, 1].max(axis=0)), [83.17, 41.58, 116.4], atol=0.06)
    # starts at rest, ends at theta*, no overshoot
    np.testing.assert_allclose(r[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(r[-1, 0], g.final_value, rtol=1e-6)
    assert np.all(r[:, 0] <= g.final_value * (1 + 1e-9))


def test_third_order_generator_derivatives_satisfy_its_ode():
    """Independent of the closed form: finite differences of the returned derivatives."""
    g = ThirdOrderCommandGenerator([1.0])
    a2, a1, a0 = g.coefficients
    h = 1e-5
    for t in (0.3, 1.0, 2.5):
        d = g.evaluate(t, 2)[:, 0]
        dp, dm = g.evaluate(t + h, 2)[:, 0], g.evaluate(t - h, 2)[:, 0]
        np.testing.assert_allclose((dp[0] - dm[0]) / (2 * h), d[1], rtol=1e-7)
        np.testing.assert_allclose((dp[1] - dm[1]) / (2 * h), d[2], rtol=1e-6)
        d3 = (dp[2] - dm[2]) / (2 * h)
        assert d3 + a2 * d[2] + a1 * d[1] + a0 * d[0] == pytest.approx(a0 * 1.0, abs=1e-6)


def test_discrete_generator_zoh_and_as_printed():
    g = DiscreteCommandGenerator.zoh([1.0], zeta=0.707, omega_rad_s=1.0, period_s=5e-4)
    # spec O18 coefficients
    assert (g.a1, g.a2) == pytest.approx((1.999293, 0.999293), abs=2e-6)
    assert (g.b1, g.b2) == pytest.approx((1.24971e-7, 1.24941e-7), rel=1e-4)
    # agrees with the continuous step response at the samples (ZOH of a step is exact)
    c = 1.0 * 0.707
    wd = np.sqrt(1 - 0.707**2)
    for t in (0.5, 2.0, 5.0):
        exact = 1 - np.exp(-c * t) * (np.cos(wd * t) + c / wd * np.sin(wd * t))
        assert g(t)[0] == pytest.approx(exact, abs=1e-9)
    # as printed (S9): poles 0.99497 and 0.00503, i.e. -10.1 rad/s at T = 0.5 ms
    p = DiscreteCommandGenerator([1.0], a1=1.0, a2=0.005, b1=0.005, b2=0.0, period_s=5e-4).poles
    np.testing.assert_allclose(np.sort(p.real), [0.00503, 0.99497], atol=1e-5)
    with pytest.raises(ParameterError, match="unit DC gain"):
        DiscreteCommandGenerator([1.0], a1=1.0, a2=0.005, b1=0.004, b2=0.0, period_s=5e-4)


# ------------------------------------------------------------------ UBC weights
def test_lyapunov_weights_match_spec_c2():
    R = lyapunov_weights(700.0, 200.0, 21.0)
    np.testing.assert_allclose(R, [[7.90789, 0.10309, 20.118], [0.10309, 0.028719, 0.000714],
                                   [20.118, 0.000714, 72.3059]], rtol=2e-4, atol=2e-6)
    E = np.array([[0, 1, 0], [-200, -21, -700], [1, 0, 0]], float)
    np.testing.assert_allclose(E.T @ R + R @ E, -np.eye(3), atol=1e-9)
    with pytest.raises(ParameterError, match="Hurwitz"):
        lyapunov_weights(700.0, 20.0, 21.0)


# ------------------------------------------------------------------ stabilizer design
def test_vsc_stabilizer_poles(vsc):
    st = vsc.stabilizer
    # F is block triangular: spectrum = rigid-law poles U locked-joint elastic poles (3.28)
    open_loop = np.linalg.eigvals(st.F)
    expected = np.concatenate([st.rigid_poles, st.elastic_poles])
    assert_same_spectrum(open_loop, expected)
    # rigid poles: -k/eps1 = -33.33 (spec S1, thesis prints -35) and -2.4745 +- j2.4752
    np.testing.assert_allclose(np.sort(st.rigid_poles.real)[[0, -1]], [-33.3333, -2.47450],
                               atol=1e-4)
    assert np.max(np.abs(st.rigid_poles.imag)) == pytest.approx(2.47521, abs=1e-4)
    # the stabilizer puts the closed loop where asked: eig(F - E L)
    achieved = np.linalg.eigvals(st.F - st.E @ st.L)
    assert_same_spectrum(achieved, st.requested_poles)
    shifted = achieved[np.abs(achieved.imag) > 5.0]
    elastic = shifted[np.abs(shifted.real + 0.5) < 1e-6]
    assert elastic.size == 8  # every elastic pole moved to -0.5 + j w


def test_ubc_stabilizer_poles(ubc):
    st = ubc.stabilizer
    # spec C2: linearized with K* v / delta: -7.330, -7.409 +- j6.372 (each twice)
    rigid = np.sort_complex(st.rigid_poles)
    np.testing.assert_allclose(rigid.real[[0, -1]], [-7.409, -7.330], atol=2e-3)
    assert np.max(np.abs(rigid.imag)) == pytest.approx(6.372, abs=2e-3)
    achieved = np.linalg.eigvals(st.F - st.E @ st.L)
    assert_same_spectrum(achieved, st.requested_poles)
    assert np.sum(np.abs(achieved.real + 1.0) < 1e-6) == 8


@pytest.mark.parametrize("law", ["vsc", "ubc"])
@pytest.mark.parametrize("with_stabilizer", [False, True])
def test_stabilizer_model_matches_linearized_closed_loop(law, with_stabilizer, arm, vsc, ubc):
    """(3.26)/(4.18) built from the thesis' derivation equal the closed loop's Jacobian
    (numerical linearization of nominal plant + law + stabilizer, no thesis simplification)."""
    ctrl = vsc if law == "vsc" else ubc
    st = ctrl.stabilizer
    model = np.linalg.eigvals(st.F - st.E @ st.L if with_stabilizer else st.F)
    loop = terminal_closed_loop(ctrl, arm, THETA_STAR, with_stabilizer)
    numeric, X0 = loop.poles, np.concatenate([loop.x_eq, loop.z_eq])
    # nominal plant: the equilibrium is q* at rest with z_s = 0, as the thesis' design assumes
    np.testing.assert_allclose(X0[arm.n:arm.nq], arm.equilibrium(THETA_STAR)[0], atol=1e-9)
    np.testing.assert_allclose(X0[2 * arm.nq:], 0.0, atol=1e-9)
    # central differences with h = 1e-7 on a system with |eig| <= 150: ~1e-5 absolute
    for p in model:
        assert np.min(np.abs(numeric - p)) < 1e-4 * max(1.0, abs(p))


def test_pole_placement_rejects_nonnegative_shift(vsc):
    st = vsc.stabilizer
    with pytest.raises(ParameterError, match="shift"):
        PolePlacementStabilizer.design(st.F, st.E, st.rigid_poles, st.elastic_poles, 0.5)


def test_elastic_linearization_rejects_pinned_modes():
    from flexarm.models.flexible_link import FlexibleArmParameters, FlexibleLink, FlexibleLinkArm

    class Tilted:  # a mode family with a root slope, as pinned modes have
        length_m, n_modes = 1.0, 1

        def evaluate(self, x, derivative=0):
            x = np.atleast_1d(x)
            return np.array([[x, np.ones_like(x), 0 * x, 0 * x, 0 * x][derivative] + 0.0])

    link = FlexibleLink(1.0, 1.0, 1.0, 1, modes=Tilted())
    arm = FlexibleLinkArm(FlexibleArmParameters(links=(link,), hub_inertias_kgm2=(1.0,),
                                                gravity_m_s2=0.0))
    with pytest.raises(ParameterError, match="clamped modes"):
        ElasticLinearization.at(arm, [0.0])


# ------------------------------------------------------------------ switching logic
def test_switching_logic_latches():
    sw = SwitchingLogic(angle_tol_rad=0.01, rate_tol_rad_s=0.02)
    star = np.array([1.0, 0.5])
    assert not sw.update(0.0, np.array([0.9, 0.5]), np.zeros(2), star)
    assert not sw.update(0.1, star, np.array([0.0, 0.05]), star)  # too fast
    assert sw.update(0.2, star + 0.005, np.array([0.01, 0.0]), star)
    assert sw.update(0.3, np.zeros(2), np.ones(2), star)  # stays closed
    assert sw.t_switch == pytest.approx(0.2)
    timed = SwitchingLogic(at_time_s=5.0)
    assert not timed.update(4.9999, star, np.zeros(2), star)
    assert timed.update(5.0, np.zeros(2), np.ones(2), star)
    assert not SwitchingLogic(never=True).update(99.0, star, np.zeros(2), star)
    with pytest.raises(ParameterError, match="exactly one"):
        SwitchingLogic(at_time_s=1.0, never=True)


# ------------------------------------------------------------------ chapter-5 law
def test_discrete_vsc_difference_equations():
    """(5.4)-(5.8) by hand on three samples: relay sign and the trapezoidal integral."""
    T = 5e-4
    c = DiscreteVariableStructureControl(T, relay_amplitude=2.0, zeta=0.707, omega_rad_s=1.0)
    ref = Constant([0.3])
    c.reset()
    fp = [0.0, 0.01, 0.02]
    fv = [0.0, 20.0, -5.0]
    r_int = 0.0
    ep_prev = None
    for k in range(3):
        u = c.step(k * T, {"theta": np.array([fp[k]]), "dtheta": np.array([fv[k]])}, ref)
        ep = 0.3 - fp[k]
        ev = 0.0 - fv[k]  # constant command: zero reference rate
        if ep_prev is not None:
            r_int += T / 2 * (ep + ep_prev)
        ep_prev = ep
        s = 2 * 0.707 * 1.0 * ep + ev + 1.0 * r_int
        assert c.log()["S"][0] == pytest.approx(s, rel=1e-12)
        assert u[0] == 2.0 * np.sign(s)


@pytest.mark.parametrize("law", ["vsc", "ubc"])
def test_stabilizer_payload_robustness_by_linearization(law, vsc, ubc):
    """Slowest closed-loop poles with the plant's payload changed, controller nominal.

    Finding (contradicts the thesis' robustness claim for -50 %, see the study doc): the
    stabilizer designed at the nominal payload keeps +50 % stable but destabilizes the
    ~40 rad/s elastic pair at -50 % with both laws.
    """
    ctrl = vsc if law == "vsc" else ubc
    shift = ctrl.stabilizer.shift
    growth = {}
    for name, (mp, jp) in {"nominal": (4.0, 1.0), "lower": (2.0, 0.5), "higher": (6.0, 1.5)}.items():
        plant = thesis_two_link_flexible(payload_mass_kg=mp, payload_inertia_kgm2=jp)
        growth[name] = terminal_closed_loop(ctrl, plant, THETA_STAR).max_real_pole
    assert growth["nominal"] == pytest.approx(shift, abs=1e-4)
    assert growth["higher"] < 0.5 * shift
    assert growth["lower"] > 0.05


@pytest.mark.parametrize("law", ["vsc", "ubc"])
def test_alternative_shift_is_robust_by_linearization(law, arm):
    """The study's alternative configuration: with the elastic poles shifted by -2 the
    linearized closed loop is stable for plant payloads 2, 3 and 6 kg (and 4 kg: -2)."""
    ctrl = (thesis_vsc if law == "vsc" else thesis_ubc)(arm, 2e-4, stabilizer_shift=-2.0)
    for mp, jp in ((2.0, 0.5), (3.0, 0.75), (4.0, 1.0), (6.0, 1.5)):
        plant = thesis_two_link_flexible(payload_mass_kg=mp, payload_inertia_kgm2=jp)
        assert terminal_closed_loop(ctrl, plant, THETA_STAR).max_real_pole < -0.5


@pytest.mark.parametrize("name", ["flexarm.models.beam_modes", "flexarm.models.flexible_link",
                                  "flexarm.paths.command_generator",
                                  "flexarm.control.stabilizer"])
def test_docstring_examples(name):
    import doctest
    import importlib

    failures, tried = doctest.testmod(importlib.import_module(name),
                                      optionflags=doctest.NORMALIZE_WHITESPACE)
    assert tried > 0 and failures == 0
