"""The static HTML report, loaded in headless Chromium: its figures decode, its tables lay out."""

import json
import os
import re
import shutil
import subprocess

import pytest
from typer.testing import CliRunner

from flexarm.cli import app
from flexarm.report.html import write_report
from flexarm.report.maps import robustness_maps
from flexarm.sweep import JOURNAL_FILE, journal_line, load_results, make_plan, prepare_out, run_row

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def _sweep_folder(folder):
    """A small sweep written by the sweep's own functions, run in-process (no Dask)."""
    plan = make_plan("demo/ge_pd_regulation", ["plant.params.stiffness_Nm_rad=[500, 2000]",
                                               "controller.gains.kp[0]=[300, 400]"],
                     overrides={"simulation.duration_s": 0.05, "simulation.compiled": False})
    prepare_out(plan, folder)
    with (folder / JOURNAL_FILE).open("a") as fh:
        for row in plan.rows:
            fh.write(journal_line(run_row(plan.base, row, plan.scenario), plan.fingerprint))
    df = load_results(folder)
    return robustness_maps(df, *plan.columns, ["rms_e_total"], folder, plan.columns)


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    root = tmp_path_factory.mktemp("results")
    runner = CliRunner()
    res = runner.invoke(app, ["reproduce", "demo", "--quick", "--out", str(root)])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["bench", "--scenario", "demo/ge_pd*", "--duration", "0.02", "--out", str(root)])
    assert res.exit_code == 0, res.output
    maps = _sweep_folder(root / "sweeps" / "small")
    return root, len(maps)


def test_report_leaves_quick_results_out_unless_asked(results):
    root, _ = results
    assert json.loads((root / "demo" / "report.json").read_text())["quick"] is True
    res = CliRunner().invoke(app, ["report", "--out", str(root)])
    assert res.exit_code == 0, res.output
    page = (root / "report.html").read_text()
    assert "Left out, quick runs" in page and "<code>demo</code>" in page
    assert 'class="pivot"' not in page  # the quick demo reproduction is not shown


def test_report_collects_every_section(results):
    root, n_maps = results
    res = CliRunner().invoke(app, ["report", "--out", str(root), "--include-quick"])
    assert res.exit_code == 0, res.output
    page = (root / "report.html").read_text()
    assert "Quick run (--quick)" in page  # included, and marked
    # one pivoted table per experiment: rows metric [unit], columns controller
    assert page.count('<table class="pivot">') >= 2
    assert "metric [unit]</th>" in page and "rms_e_total [rad]</td>" in page
    # machine keys are shown as human headers with units
    assert "controller cost [us/step]</th>" in page and ">controller_us_per_step<" not in page
    assert "demo/ge_pd_regulation: varying plant.params.stiffness_Nm_rad, controller.gains.kp[0]" in page
    for anchor in ("reproductions", "compare", "bench", "sweeps"):
        assert f'id="{anchor}"' in page
    assert "sweeps/small" in page
    assert "none found (run flexarm compare)" in page  # no comparison in this folder: said so
    # demo figures (one per demo scenario) + the sweep's maps, all embedded
    n_png, n_gif = page.count('src="data:image/png;base64,'), page.count('src="data:image/gif;base64,')
    assert n_png + n_gif == page.count("<img") and n_png >= 2 + n_maps
    assert n_gif == 1  # the demo's headline experiment, animated


def test_report_refuses_a_missing_folder(tmp_path):
    res = CliRunner().invoke(app, ["report", "--out", str(tmp_path / "nothing")])
    assert res.exit_code == 2 and "no such folder" in " ".join(res.output.split())  # Rich wraps lines


# Outside CI a missing browser skips; in CI (scripts/test.sh installs it) it fails.
@pytest.mark.skipif(CHROMIUM is None and not os.environ.get("CI"),
                    reason="chromium not installed (scripts/install_chromium.sh)")
def test_report_renders_in_headless_chromium(results, tmp_path):
    assert CHROMIUM is not None, "CI: chromium missing; scripts/install_chromium.sh should install it"
    root, n_maps = results
    page = write_report(root, tmp_path / "page.html", include_quick=True)
    shutil.rmtree(root / "sweeps")  # the page is self-contained: its figures do not need the files
    proc = subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--window-size=1280,900",
                           "--virtual-time-budget=10000", "--dump-dom", page.as_uri()],
                          capture_output=True, text=True, timeout=90)
    assert proc.returncode == 0, proc.stderr[-2000:]
    body = re.search(r"<body([^>]*)>", proc.stdout)
    assert body, proc.stdout[:500]
    attrs = dict(re.findall(r'data-([a-z-]+)="(\d+)"', body.group(1)))
    assert int(attrs["images-total"]) >= 2 + n_maps
    assert attrs["images-rendered"] == attrs["images-total"]
    assert int(attrs["tables-total"]) >= 3  # paper vs ours, bench, sweep summary
    assert attrs["tables-rendered"] == attrs["tables-total"]
    assert attrs["animations-total"] == "1" and attrs["animations-rendered"] == "1"  # the GIF decodes
    # every table fits the 1280 px window (wide ones scroll inside their box, the page does not)
    assert int(attrs["page-width"]) <= int(attrs["view-width"]) <= 1280, attrs
