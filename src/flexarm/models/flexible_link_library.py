"""Named flexible-link robots: the thesis' two-link arm (Appendix A) and its chapter-5 link.

All are registered robots (``flexarm list robots``) built on
:class:`~flexarm.models.flexible_link.FlexibleLinkArm`; ``thesis_two_link_fe`` is the
finite-element reference of the two-link arm (:mod:`flexarm.models.beam_fe`).
"""

from __future__ import annotations

import numpy as np

from flexarm.models.beam_fe import ModalSensorArm, fe_arm_parameters
from flexarm.models.beam_modes import ClampedFreeModes
from flexarm.models.flexible_link import FlexibleArmParameters, FlexibleLink, FlexibleLinkArm
from flexarm.models.mode_families import with_mode_family
from flexarm.registry import register_robot


def _thesis_parameters(payload_mass_kg, payload_inertia_kgm2, n_modes, gravity_m_s2,
                       damping_ratio, tip_slope_coupling,
                       geometric_stiffening) -> FlexibleArmParameters:
    link = FlexibleLink(length_m=1.0, mass_kg=5.0, flexural_rigidity_nm2=1000.0,
                        n_modes=n_modes, damping_ratios=(damping_ratio,) * n_modes
                        if damping_ratio else ())
    return FlexibleArmParameters(
        links=(link, link), hub_inertias_kgm2=(1.0, 0.8), joint_masses_kg=(1.0,),
        payload_mass_kg=payload_mass_kg, payload_inertia_kgm2=payload_inertia_kgm2,
        gravity_m_s2=gravity_m_s2, tip_slope_coupling=tip_slope_coupling,
        geometric_stiffening=geometric_stiffening)


@register_robot("thesis_two_link_flexible", "two-link flexible arm of the VSC/UBC thesis "
                                           "(Appendix A), vertical plane")
def thesis_two_link_flexible(payload_mass_kg: float = 4.0, payload_inertia_kgm2: float = 1.0,
                             n_modes: int = 2, gravity_m_s2: float = 9.81,
                             damping_ratio: float = 0.0,
                             tip_slope_coupling: bool = True,
                             mode_family: str = "clamped_free",
                             mode_theta_deg: tuple[float, float] = (0.0, 0.0),
                             tip_body_first_moment: bool = True,
                             tip_body_joint: str | None = None,
                             geometric_stiffening: bool = False,
                             sensor_modes: int = 0) -> FlexibleLinkArm:
    """Thesis Appendix A: m1 = m2 = 5 kg (OCR "bkg", spec R16), EI = 1000 N m^2, L = 1 m,
    joint mass 1 kg at joint 2, hub inertias J0 = 1 and J01 = 0.8 kg m^2, nominal payload
    4 kg / 1 kg m^2; gravity along OX (down, spec O6: 9.81 m/s^2); undamped by default
    (thesis: frictionless, spec O7).

    ``mode_family`` (:data:`flexarm.models.mode_families.FAMILIES`): the thesis' clamped-free
    modes by default; ``tip_body`` takes each link's tip body (the distal arm, rigid) at
    the joint angles ``mode_theta_deg`` (only joint 2 matters), with or without its first
    moment, with joint 2 locked (the distal arm rigidly on link 1's tip) or free
    (``tip_body_joint="free"``: pivoting on it; see ``distal_tip_bodies``);
    ``pinned_tip_body`` is the free-joint family: each link pinned at its hub (its own hub
    inertia) with the free-joint tip body. ``tip_body_joint`` defaults to the family's own
    condition (locked for ``tip_body``, free for ``pinned_tip_body``).
    ``geometric_stiffening`` is off by default: the thesis' model (2.1)-(2.3) has no
    foreshortening. ``sensor_modes > 0``: the ``delta`` outputs are the deflection's
    coordinates on that many clamped-free modes per link (a many-mode plant read by a
    controller designed on fewer modes, as ``thesis_two_link_fe``)."""
    params = _thesis_parameters(payload_mass_kg, payload_inertia_kgm2, n_modes, gravity_m_s2,
                                damping_ratio, tip_slope_coupling, geometric_stiffening)
    if mode_family != "clamped_free":
        params = with_mode_family(params, mode_family, np.deg2rad(mode_theta_deg),
                                  tip_body_first_moment, tip_body_joint)
    if sensor_modes:
        return ModalSensorArm(params, tuple(ClampedFreeModes(lk.length_m, sensor_modes)
                                            for lk in params.links))
    return FlexibleLinkArm(params)


@register_robot("thesis_two_link_fe", "finite-element reference of the thesis' two-link "
                                     "flexible arm (Hermite-cubic elements)")
def thesis_two_link_fe(payload_mass_kg: float = 4.0, payload_inertia_kgm2: float = 1.0,
                       n_elements: int = 4, gravity_m_s2: float = 9.81,
                       damping_ratio: float = 0.0,
                       tip_slope_coupling: bool = True,
                       geometric_stiffening: bool = True,
                       sensor_modes: int = 2, reduced_modes: int = 0) -> ModalSensorArm:
    """The arm of ``thesis_two_link_flexible`` with each link cut into ``n_elements``
    Euler-Bernoulli elements (2 n_elements nodal coordinates per link), with geometric
    stiffening by default (a reference model); ``damping_ratio`` applies to every clamped
    eigenmode of each link. Its ``delta``/``ddelta`` outputs are the coordinates of the
    deflection on ``sensor_modes`` clamped-free modes per link (the thesis controllers'
    model; the first state coordinates of each link, :class:`~flexarm.models.beam_fe.ModalSensorArm`),
    its nodal coordinates are ``fe_delta``/``fe_ddelta``. ``reduced_modes > 0``: each
    link keeps only its lowest ``reduced_modes`` element eigenmodes with the distal arm
    (stretched, locked) as a tip body (:class:`~flexarm.models.beam_fe.ReducedElements`), whose
    coordinates are then ``fe_delta``; 0 keeps every nodal coordinate."""
    params = _thesis_parameters(payload_mass_kg, payload_inertia_kgm2, 1, gravity_m_s2, 0.0,
                                tip_slope_coupling, geometric_stiffening)
    sensors = tuple(ClampedFreeModes(lk.length_m, sensor_modes) for lk in params.links)
    return ModalSensorArm(fe_arm_parameters(params, n_elements,
                                            (damping_ratio,) if damping_ratio else (),
                                            reduced_modes), sensors)


# Chapter-5 link: the thesis gives only "1 m long, 1 inch wide" on a DC-motor shaft. We take
# an aluminium strip (E = 70 GPa, 2700 kg/m^3) 25.4 mm x 3 mm: rho A = 0.2057 kg/m,
# EI = 70e9 * 0.0254 * 0.003^3 / 12 = 4.00 N m^2 (first clamped mode 2.5 Hz), moving in the
# horizontal plane (spec O17, invented data).
DSP_LINK_WIDTH_M = 0.0254
DSP_LINK_THICKNESS_M = 0.003
DSP_LINK_DENSITY_KG_M3 = 2700.0
DSP_LINK_YOUNG_PA = 70e9


@register_robot("thesis_dsp_single_link", "single flexible link of the thesis' DSP experiment "
                                         "(chapter 5; beam data chosen, see docstring)",
                renamed={"hub_viscous_nms_rad": "hub_viscous_Nms_rad"})
def thesis_dsp_single_link(hub_inertia_kgm2: float = 0.01, hub_viscous_Nms_rad: float = 0.05,
                           n_modes: int = 2, damping_ratio: float = 0.01,
                           payload_mass_kg: float = 0.0,
                           geometric_stiffening: bool = False) -> FlexibleLinkArm:
    """1 m x 25.4 mm x 3 mm aluminium strip clamped to a DC-motor hub (J_h = 0.01 kg m^2,
    viscous friction 0.05 N m s/rad), horizontal plane, 1 % modal damping; no geometric
    stiffening by default (the thesis' model)."""
    area = DSP_LINK_WIDTH_M * DSP_LINK_THICKNESS_M
    ei = DSP_LINK_YOUNG_PA * DSP_LINK_WIDTH_M * DSP_LINK_THICKNESS_M**3 / 12.0
    link = FlexibleLink(length_m=1.0, mass_kg=DSP_LINK_DENSITY_KG_M3 * area,
                        flexural_rigidity_nm2=ei, n_modes=n_modes,
                        damping_ratios=(damping_ratio,) * n_modes if damping_ratio else ())
    return FlexibleLinkArm(FlexibleArmParameters(
        links=(link,), hub_inertias_kgm2=(hub_inertia_kgm2,), payload_mass_kg=payload_mass_kg,
        gravity_m_s2=0.0, joint_viscous_nms_rad=(hub_viscous_Nms_rad,),
        geometric_stiffening=geometric_stiffening))
