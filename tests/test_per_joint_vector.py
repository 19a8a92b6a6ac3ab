"""The one per-joint validator (gains of controllers, parameters of plants)."""

import numpy as np
import pytest

from flexarm.errors import ParameterError, ShapeError, per_joint_vector


def test_broadcast_and_lengths():
    np.testing.assert_array_equal(per_joint_vector("k", 2.0, 3), [2.0, 2.0, 2.0])
    np.testing.assert_array_equal(per_joint_vector("k", [2.0], 3), [2.0, 2.0, 2.0])
    np.testing.assert_array_equal(per_joint_vector("k", [1.0, 2.0]), [1.0, 2.0])
    np.testing.assert_array_equal(per_joint_vector("k", 5.0), [5.0])
    with pytest.raises(ShapeError, match=r"controller.gains.kp: expected a scalar or 2 values "
                                         r"\(one per joint\), got shape \(3,\)"):
        per_joint_vector("controller.gains.kp", [1.0, 2.0, 3.0], 2)
    with pytest.raises(ShapeError, match="k: expected a scalar or a list of values"):
        per_joint_vector("k", [[1.0, 2.0]])


@pytest.mark.parametrize("value, kw, message", [
    (np.nan, {}, "must be finite"),
    (0.0, {"positive": True}, "must be positive"),
    (-1.0, {"nonnegative": True}, "must be >= 0"),
])
def test_sign_and_finiteness(value, kw, message):
    with pytest.raises(ParameterError, match=f"stiffness: {message}"):
        per_joint_vector("stiffness", value, 2, **kw)
    assert per_joint_vector("stiffness", -1.0, 2)[0] == -1.0  # no sign asked, none checked

