"""Listing without importing (issue 12): the sources' index equals what importing registers,
and the light entry points import no study, plotting, Dask or Pinocchio."""

import subprocess
import sys
from pathlib import Path

from flexarm.registry import CONTROLLERS, IMPORT_ERRORS, REFERENCES, ROBOTS, STUDIES, _scan_sources, load_all

SRC = Path(__file__).resolve().parents[1] / "src"
HEAVY = ("matplotlib", "dask", "pinocchio", "flexarm.reproduce")


def test_source_index_equals_what_importing_registers():
    index = _scan_sources()  # the scan itself, not a cached copy
    load_all()
    assert IMPORT_ERRORS == {}
    for reg in (ROBOTS, CONTROLLERS, REFERENCES, STUDIES):
        imported = {e.name: (e.factory.__module__, e.description) for e in reg.entries()}
        assert {k: tuple(v) for k, v in index[reg.kind].items()} == imported, reg.kind
        assert reg.listing() == sorted((k, v[1]) for k, v in imported.items())
    assert len(index["study"]) >= 5 and len(index["controller"]) >= 20


def _modules_after(code: str) -> set[str]:
    code += "\nimport sys\nprint('MODULES ' + ' '.join(sorted(sys.modules)))"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                          env={"PYTHONPATH": str(SRC), "PATH": "/usr/bin:/bin"})
    assert proc.returncode == 0, proc.stderr[-2000:]
    return set(proc.stdout.strip().splitlines()[-1].split()[1:])


def _heavy(mods):
    return sorted(m for m in mods if any(m == h or m.startswith(h + ".") for h in HEAVY))


def test_import_flexarm_is_light():
    mods = _modules_after("import flexarm")
    assert _heavy(mods) == []
    assert "numba" not in mods and "scipy" not in mods


def test_help_and_list_import_no_study():
    for argv in (["--help"], ["list"], ["list", "controllers", "--json"]):
        mods = _modules_after("import sys\nfrom flexarm.cli import app\n"
                              f"sys.argv = ['flexarm', *{argv!r}]\n"
                              "try:\n    app()\nexcept SystemExit as e:\n    assert e.code in (0, None)\n")
        assert _heavy(mods) == [], argv
        assert "numba" not in mods, argv


def test_building_a_ge_scenario_imports_only_what_it_uses():
    mods = _modules_after("from flexarm.scenario import build, load_scenario\n"
                          "build(load_scenario('demo/ge_singular_perturbation'))")
    assert _heavy(mods) == []
    assert "flexarm.control.bounded_adaptive" not in mods  # another controller family's module
