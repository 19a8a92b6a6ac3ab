"""Time references (joint trajectories) and geometric paths."""

from flexarm.paths.references import (
    Constant,
    PolynomialRestToRest,
    Reference,
    Sinusoid,
)

__all__ = ["Constant", "PolynomialRestToRest", "Reference", "Sinusoid"]
