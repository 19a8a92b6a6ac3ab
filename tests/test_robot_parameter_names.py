"""Robot factory parameters follow one naming convention (docs/ARCHITECTURE.md, robot
parameter names); a former name is an error naming the new one."""

import pytest

from flexarm.errors import ScenarioError
from flexarm.registry import ROBOTS
from flexarm.scenario import build, load_scenario
from flexarm.sweep import make_plan, validate_plan

#: The unit suffixes of SI quantities (the scenario fields' style, `period_s`).
UNIT_SUFFIXES = ("_Nm_rad", "_Nms_rad", "_m_s2", "_kg", "_kgm2", "_m", "_s", "_hz", "_deg")
#: Names of no physical unit: ratios, counts, switches, choices.
DIMENSIONLESS = {"damping_ratio", "gear_ratio", "output_alpha", "coupling", "n_modes", "n_elements",
                 "sensor_modes", "reduced_modes", "tip_body_joint", "mode_type", "mode_family",
                 "geometric_stiffening", "tip_slope_coupling", "force_frame", "force_model", "mismatch"}
#: The paper's symbols, kept as printed (units in the factory's docstring).
PAPER_SYMBOLS = {"p", "m1", "m2", "l1", "l2", "lc1", "lc2", "I1", "I2", "J2", "h3", "EI",
                 "forearm_l", "arm_L", "motor_offset_R", "half_length_h", "half_length_d",
                 "workspace_centre_z", "tip_body_first_moment"}
#: A derived nominal model's source: the robot it is derived from and that robot's parameters.
DERIVED = {"robot", "params"}
#: Per-joint drive terms shared by the elastic-joint robots, not yet suffixed (listed in the docs).
DRIVE_TERMS = {"motor_inertia", "joint_damping", "motor_viscous", "motor_coulomb"}
#: Former names, each of which must be gone and rejected.
FORMER = {"stiffness", "g", "zeta", "payload_kg", "payload_mass", "payload_inertia", "hub_viscous_nms_rad"}


def _conforms(name: str) -> bool:
    return (name.endswith(UNIT_SUFFIXES) or name.endswith("_scale")
            or name in DIMENSIONLESS | PAPER_SYMBOLS | DRIVE_TERMS | DERIVED)


@pytest.mark.parametrize("entry", ROBOTS.entries(), ids=lambda e: e.name)
def test_robot_parameters_follow_the_convention(entry):
    params = set(entry.parameters())
    assert not params & FORMER, f"{entry.name}: former names {params & FORMER}"
    assert [p for p in params if not _conforms(p)] == []
    renamed = entry.extra.get("renamed", {})
    assert set(renamed.values()) <= params, f"{entry.name}: renamed to a name it does not take"


def test_every_former_name_is_mapped_by_a_robot():
    mapped = set().union(*(e.extra.get("renamed", {}) for e in ROBOTS.entries()))
    assert mapped == FORMER


@pytest.mark.parametrize("robot, old, new", [
    ("ge_elastic_2link", "stiffness", "stiffness_Nm_rad"),
    ("ge_elastic_2link", "g", "gravity_m_s2"),
    ("comau_racer_elastic", "payload_kg", "payload_mass_kg"),
    ("flexarm_beam", "zeta", "damping_ratio"),
    ("flexarm_beam_fe", "payload_inertia", "payload_inertia_kgm2"),
])
def test_former_name_is_an_error_naming_the_new_one(robot, old, new):
    with pytest.raises(ScenarioError, match=rf"plant\.params\.{old}: renamed to {new}"):
        ROBOTS.get(robot).build("plant.params", **{old: 1.0})


def test_former_name_in_a_scenario_override():
    sc = load_scenario("demo/ge_pd_regulation", {"plant.params.stiffness": 500.0})
    with pytest.raises(ScenarioError, match=r"plant\.params\.stiffness: renamed to stiffness_Nm_rad"):
        build(sc)


def test_former_name_in_the_nominal_model():
    sc = load_scenario("compare/pd_gravity", {"controller.nominal.params.g": 9.0})
    with pytest.raises(ScenarioError, match=r"controller\.nominal\.params\.g: renamed to gravity_m_s2"):
        build(sc)


def test_renamed_parameter_keeps_its_meaning():
    new = ROBOTS.get("ge_elastic_2link").build("plant.params", stiffness_Nm_rad=321.0, gravity_m_s2=3.0)
    assert list(new.K) == [321.0, 321.0]
    default = ROBOTS.get("ge_elastic_2link").build("plant.params")
    q = [0.3, -0.2]
    assert new.rigid.gravity(q) == pytest.approx(default.rigid.gravity(q) * 3.0 / 9.81)


@pytest.mark.parametrize("vary", ["plant.params.stiffness=[500, 1000]",
                                  "plant.params.stiffness*=uniform(0.8, 1.2)"])
def test_former_name_in_a_sweep(vary):
    with pytest.raises(ScenarioError, match=r"plant\.params\.stiffness: renamed to stiffness_Nm_rad"):
        validate_plan(make_plan("demo/ge_pd_regulation", [vary], samples=2))
