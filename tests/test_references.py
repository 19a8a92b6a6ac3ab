"""Joint references: exact derivatives, boundary conditions, smoothness, registry health."""

import numpy as np
import pytest

from flexarm.errors import ParameterError, TrajectoryError
from flexarm.paths.references import MAX_REST_ORDER, Constant, PolynomialRestToRest, Sinusoid


@pytest.mark.parametrize("ref", [
    PolynomialRestToRest([0.0, 1.0], [1.0, -0.5], 2.0, t0_s=0.5, rest_order=4),
    Sinusoid([0.1, 0.2], [10.0, 3.0], [np.pi / 6, 0.0], [0.0, 0.3]),
])
def test_derivatives_match_central_differences(ref):
    h = 1e-5
    for t in np.linspace(0.6, 2.4, 7):
        d = ref.evaluate(t, 4)
        fd = (ref.evaluate(t + h, 3) - ref.evaluate(t - h, 3)) / (2 * h)
        np.testing.assert_allclose(fd, d[1:], rtol=1e-5, atol=1e-4)


def test_rest_to_rest_boundary_conditions():
    ref = PolynomialRestToRest([0.0], [2.0], 1.5, t0_s=0.2, rest_order=3)
    start, end = ref.evaluate(0.2, 3), ref.evaluate(1.7, 3)
    np.testing.assert_allclose(start[:, 0], [0, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(end[:, 0], [2, 0, 0, 0], atol=1e-12)
    # odd symmetry about the midpoint: q(mid) = half way
    assert ref(0.95)[0] == pytest.approx(1.0)
    # the peak velocity of the septic is 35/16 of the mean velocity
    v = ref.sample(np.linspace(0.2, 1.7, 3001), 1)[:, 1, 0]
    assert v.max() == pytest.approx(35 / 16 * 2.0 / 1.5, rel=1e-6)


def test_vectorized_sample_equals_pointwise():
    ref = PolynomialRestToRest([0.0, 1.0], [1.0, -0.5], 2.0, rest_order=3)
    t = np.linspace(-0.5, 2.5, 41)
    pointwise = np.stack([ref.evaluate(ti, 2) for ti in t])
    np.testing.assert_allclose(ref.sample(t, 2), pointwise, atol=1e-12)


def test_smoothness_is_enforced():
    with pytest.raises(TrajectoryError, match="only C3"):
        PolynomialRestToRest([0.0], [1.0], 1.0, rest_order=3).evaluate(0.5, 4)
    assert Constant([1.0, 2.0]).evaluate(3.0, 6).shape == (7, 2)


def test_every_module_imports():
    from flexarm.registry import IMPORT_ERRORS, load_all

    load_all()
    assert IMPORT_ERRORS == {}


def test_rest_order_beyond_what_float64_evaluates_is_refused():
    """The highest accepted order still lands on q1 at rest; one more is refused by name."""
    ref = PolynomialRestToRest([0.0], [1.0], 1.0, rest_order=MAX_REST_ORDER)
    end = ref.evaluate(1.0, 2)
    assert abs(end[0][0] - 1.0) < 1e-9 and abs(end[1][0]) < 1e-9 and abs(end[2][0]) < 1e-9
    with pytest.raises(ParameterError, match="rest_order: at most"):
        PolynomialRestToRest([0.0], [1.0], 1.0, rest_order=MAX_REST_ORDER + 1)


def test_sinusoid_joints_on_one_sine_sample_as_each_alone():
    """Columns with the same omega and phase share their sin: bit for bit as each joint alone."""
    ref = Sinusoid([0.1, 0.3, 0.2, 0.4], [10.0, 10.0, 3.0, 10.0], [0.0, 0.0, 0.5, -0.0], [0.5, 0.0, 0.1, 0.0])
    t = np.linspace(0.0, 2.0, 2001)
    for i in range(ref.n):
        alone = Sinusoid([ref.amplitude[i]], ref.omega[i], ref.phase[i], ref.offset[i])
        np.testing.assert_array_equal(ref.sample(t, 2)[..., i].view(np.int64),
                                      alone.sample(t, 2)[..., 0].view(np.int64))
