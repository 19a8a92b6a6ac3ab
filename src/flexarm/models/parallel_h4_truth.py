"""What the simulated ("real") H4 has that the controllers' model neglects, in one place.

The controllers of Vivas & Poignet (2005) use the lumped model (19)-(25) with the
identified parameters of Table 1. A simulation whose plant were that same model
would make computed torque exact and the comparison meaningless, so the plant
differs from it by the mismatch sets below (spec section 9.1):

``M0``
    truth = nominal (no friction); a sanity check, computed torque is then nearly exact.
``M1`` (default)
    * inertias 5 % above Table 1 (I_mot,i and I_nac), about twice Table 1's largest
      relative standard deviation (3.7 %) and 2-4 times the others;
    * nacelle mass 1.05 x 0.984 kg + 0.1 kg: the nacelle-side half of four carbon
      parallelograms of 0.05 kg each;
    * elbow point masses of 0.025 kg at each B_i (the other half of the parallelograms):
      inertia m_el l^2 on motor i and gravity torque -m_el g l cos q_i;
    * forearm gravity, absent from (19): 0.30 kg with its centre of mass at l/2;
    * motor friction tau_fr = 0.02 dq + 0.15 tanh(dq / 0.01) N m.
``M2`` (harsher)
    M1 with inertias 15 % above Table 1; the scenario adds a one-sample actuation delay.

Sensors and timing (encoders, first-order differences, 1.5 ms) are scenario settings,
not plant properties.
"""

from __future__ import annotations

from flexarm.errors import ParameterError
from flexarm.models.parallel_h4 import H4DynamicParameters, H4Geometry, ParallelH4Robot
from flexarm.registry import register_robot

#: Table 1 of Vivas & Poignet (2005): the controllers' nominal model.
TABLE1 = H4DynamicParameters()

#: Parallelograms: 4 x 0.05 kg, half on the nacelle, half at the elbows (kg).
PARALLELOGRAM_MASS_KG = 0.05


def _with_neglected_terms(inertia_factor: float) -> H4DynamicParameters:
    """Table 1 with inertia errors, arm masses, forearm gravity and friction (M1, M2)."""
    return TABLE1.scaled(
        inertia=inertia_factor,
        nacelle_mass=1.05 + 4 * PARALLELOGRAM_MASS_KG / 2 / TABLE1.nacelle_mass,
        elbow_mass=PARALLELOGRAM_MASS_KG / 2, forearm_mass=0.30,
        viscous=(0.02,) * 4, coulomb=(0.15,) * 4, coulomb_velocity=0.01,
    )


#: Mismatch sets: the simulated robot's parameters.
MISMATCH = {"M0": TABLE1, "M1": _with_neglected_terms(1.05), "M2": _with_neglected_terms(1.15)}


def truth_parameters(mismatch: str = "M1") -> H4DynamicParameters:
    """The simulated robot's dynamic parameters for a mismatch set name."""
    try:
        return MISMATCH[mismatch]
    except KeyError:
        raise ParameterError(
            f"mismatch: unknown set '{mismatch}' (known: {', '.join(sorted(MISMATCH))})"
        ) from None


@register_robot("h4_nominal", "H4 parallel robot, lumped model (19)-(25) with Table 1 (Vivas 2005)")
def h4_nominal(forearm_l: float = 0.25, arm_L: float = 0.60, motor_offset_R: float = 0.20,
               half_length_h: float = 0.05, half_length_d: float = 0.05,
               workspace_centre_z: float = -0.525) -> ParallelH4Robot:
    """The controllers' model: Table 1 values, no arm masses, no friction."""
    geometry = H4Geometry(forearm_l, arm_L, motor_offset_R, half_length_h, half_length_d,
                          workspace_centre=(0.0, 0.0, workspace_centre_z, 0.0))
    return ParallelH4Robot(geometry, TABLE1)


@register_robot("h4_truth", "Simulated H4: Table 1 plus arm masses, friction, parameter errors")
def h4_truth(mismatch: str = "M1", forearm_l: float = 0.25, arm_L: float = 0.60,
             motor_offset_R: float = 0.20, half_length_h: float = 0.05,
             half_length_d: float = 0.05, workspace_centre_z: float = -0.525) -> ParallelH4Robot:
    """The "real" robot of the simulations, with mismatch set M0, M1 (default) or M2."""
    geometry = H4Geometry(forearm_l, arm_L, motor_offset_R, half_length_h, half_length_d,
                          workspace_centre=(0.0, 0.0, workspace_centre_z, 0.0))
    return ParallelH4Robot(geometry, truth_parameters(mismatch))
