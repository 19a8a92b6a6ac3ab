"""The thesis reproduction in quick mode: records, figures, JSON shape."""

import json
import math

import pytest

from flexarm.scenario import load_scenario


@pytest.fixture(scope="module")
def report(quick_study):
    return quick_study("thesis")[0]


def test_records_cover_every_case_and_metric(report):
    exps = {r.experiment for r in report.records}
    # V0-V6, U0-U5, V1n, U1n, the alternative configuration V1r, V3r, V4r, U1r, U3r, U4r, and
    # the cases that finish on the finite-element truth plant (V3, U1, U3, U4)
    assert sum(e.startswith(("V", "U")) for e in exps) == 25
    assert sum(e.endswith("FE truth plant") for e in exps) == 4
    metrics = {r.metric.split("[")[0] for r in report.records}
    for m in ("max_abs_dtheta_deg_s", "max_abs_u", "max_abs_e_deg", "max_abs_tip_deflection",
              "elastic_pole_1.im", "rigid_pole_1.re", "closed_elastic_pole_1.re",
              "terminal_rms_u"):
        assert m in metrics
    # every paper value is the scenario file's published one (metric[i + 1] is index i), and
    # every ratio is ours over it
    # (the file's design values, poles and switching times, are records of other experiments)
    run_metrics = ("max_abs_dtheta_deg_s", "max_abs_u", "max_abs_e_deg", "max_abs_tip_deflection")
    published = {(p.metric, (p.index or 0) + 1): p.value for p in load_scenario("thesis/vsc").published
                 if p.metric in run_metrics}
    assert len(published) == 8
    nominal = [r for r in report.records if r.experiment == "V1 VSC, nominal" and r.paper is not None]
    assert len(nominal) == len(published)
    for r in nominal:
        metric, _, index = r.metric.rstrip("]").partition("[")
        assert r.paper == published[(metric, int(index))]
        assert r.ratio == pytest.approx(r.ours / r.paper, rel=1e-12)


def test_records_as_json(report):
    rows = json.loads(json.dumps([r.as_dict() for r in report.records]))
    assert set(rows[0]) == {"study", "experiment", "controller", "metric", "unit", "paper",
                            "ours", "ratio"}
    for row in rows:
        assert row["study"] == "thesis"
        if row["paper"] not in (None, 0) and row["ours"] is not None:
            assert math.isclose(row["ratio"], row["ours"] / row["paper"])


def test_figures_written(report):
    assert len(report.figures) == 2  # quick mode: one two-link figure and the DSP figure
    for f in report.figures:
        assert f.exists() and f.stat().st_size > 10_000
