"""Compiled kernels are compiled once per machine and loaded by later processes (issue 12)."""

import json
import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flexarm.kernel import Kernel, block, pack_blocks
from flexarm.models.planar2r import ge_gravity

SRC = Path(__file__).resolve().parents[1] / "src"

RUN = """
import json
from flexarm.scenario import load_scenario, run_scenario
r = run_scenario(load_scenario("demo/ge_pd_regulation"), {"simulation.duration_s": 0.05})
print(json.dumps({"compile_s": r.metrics["compile_s"], "meta_compile_s": r.meta["compile_s"],
                  "compiled_loop": r.meta["compiled_loop"], "wall_time": r.metrics["wall_time"]}))
"""


def _run(env):
    proc = subprocess.run([sys.executable, "-c", RUN], env=env, capture_output=True, text=True,
                          timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1]), proc.stdout + proc.stderr


def _files(root: Path) -> dict:
    return {p: (p.stat().st_size, p.stat().st_mtime_ns) for p in root.rglob("*") if p.is_file()}


def _chmod_tree(root: Path, writable: bool):
    for p in [root, *root.rglob("*")]:
        mode = p.stat().st_mode
        p.chmod(mode | stat.S_IWUSR if writable else mode & ~(stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH))


@pytest.fixture
def installed_read_only(tmp_path):
    """A copy of the package in a read-only folder, as a system-wide install."""
    site = tmp_path / "site"
    shutil.copytree(SRC / "flexarm", site / "flexarm", ignore=shutil.ignore_patterns("__pycache__"))
    _chmod_tree(site, writable=False)
    yield site
    _chmod_tree(site, writable=True)


def test_second_process_loads_what_the_first_compiled(tmp_path, installed_read_only):
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "NUMBA_DISABLE_JIT")}
    env.update(FLEXARM_CACHE_DIR=str(tmp_path / "cache"), PYTHONPATH=str(installed_read_only),
               NUMBA_DEBUG_CACHE="1")
    first, _ = _run(env)
    files = _files(tmp_path / "cache")
    assert any(p.suffix == ".nbc" for p in files), "numba wrote nothing under FLEXARM_CACHE_DIR"
    assert any(p.parent.name == "kernels" for p in files)
    second, log = _run(env)
    assert first["compiled_loop"] and second["compiled_loop"]
    assert _files(tmp_path / "cache") == files, "the second run wrote to the cache"
    assert "data saved" not in log and "data loaded" in log
    assert second["compile_s"] <= first["compile_s"] / 10
    assert first["compile_s"] == first["meta_compile_s"]


def test_kernel_binds_module_level_functions_only():
    p = pack_blocks([1.0, 2.0], 3.0, np.arange(4.0))
    assert np.array_equal(block(p, 2), np.arange(4.0)) and block(p, 1)[0] == 3.0
    with pytest.raises(TypeError, match="module-level"):
        Kernel(lambda x: x)
    assert Kernel(ge_gravity).deps == ()


def test_modules_from_older_sources_are_pruned(tmp_path, monkeypatch):
    import numba

    from flexarm.sim.kernel_cache import _prune

    kernels, nb = tmp_path / "kernels", tmp_path / "numba" / "kernels_0123"
    kernels.mkdir()
    nb.mkdir(parents=True)
    # combination aaaa from four older source versions (written at t = 1..4), bbbb from one
    versions = [f"flexarm_kernels_aaaa_000{i}" for i in range(1, 5)]
    other = "flexarm_kernels_bbbb_0001"
    for i, stem in enumerate([*versions, other], start=1):
        for f in (kernels / f"{stem}.py", nb / f"{stem}.loop-30.py311.nbi"):
            f.write_text("")
            os.utime(f, (i, i))
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path / "numba"))
    _prune(kernels, "aaaa")
    # the two most recent other versions of aaaa stay (switching checkouts does not
    # recompile), the older ones go with their numba files; other combinations are untouched
    kept = sorted(p.name for p in tmp_path.rglob("*.py*"))
    assert kept == sorted(f"{stem}{ext}" for stem in (*versions[2:], other)
                          for ext in (".py", ".loop-30.py311.nbi"))


def test_an_unwritable_cache_warns_and_still_runs(tmp_path, monkeypatch):
    from flexarm.models.library import ge_elastic_2link
    from flexarm.sim import kernel_cache

    blocked = tmp_path / "file"
    blocked.write_text("")  # a file where the cache folder should be: nothing can be written
    monkeypatch.setattr(kernel_cache, "kernels_dir", lambda: blocked / "kernels")
    kernel_cache._module.cache_clear()
    f, p = ge_elastic_2link().compiled_rhs()
    with pytest.warns(UserWarning, match="FLEXARM_CACHE_DIR"):
        step = kernel_cache.rk4_stepper(f)
    x = np.zeros(8)
    assert np.all(np.isfinite(step(x, np.zeros(2), np.zeros((2, 2)), p, 1e-4)))
    kernel_cache._module.cache_clear()


def _demo_roots():
    from flexarm.scenario import build, load_scenario
    from flexarm.sim import kernel_cache

    b = build(load_scenario("demo/ge_pd_regulation"))
    rhs = kernel_cache._as_kernel(b.plant.compiled_rhs()[0])
    ctrl = kernel_cache._as_kernel(b.controller.compiled_kernel(b.reference)[0])
    return kernel_cache._roots(rhs, ctrl)


def _edited(monkeypatch, module):
    """The digest of the demo's kernels with ``module``'s source edited."""
    from flexarm.sim import kernel_cache

    read = kernel_cache._module_source
    monkeypatch.setattr(kernel_cache, "_module_source",
                        lambda name: read(name) + (b"\n# edited\n" if name == module else b""))
    digest = kernel_cache.dependency_digest(_demo_roots())
    monkeypatch.setattr(kernel_cache, "_module_source", read)
    return digest


def test_a_kernel_is_keyed_by_the_sources_it_depends_on(monkeypatch):
    from flexarm.sim.kernel_cache import _dependencies, dependency_digest

    roots = _demo_roots()
    modules, _ = _dependencies(roots)
    # PD + gravity on the Ge arm: the kernels' own modules, and flexarm.kernel, reached only
    # through the global `block` that pd_gravity_kernel calls
    assert {"flexarm.control.pd", "flexarm.models.elastic_joint", "flexarm.models.planar2r",
            "flexarm.paths.references", "flexarm.kernel", "flexarm.sim.compiled_loop",
            "flexarm.sim.integrators"} == modules
    key = dependency_digest(roots)
    for unrelated in ("flexarm.control.variable_structure", "flexarm.scenario", "flexarm.sim.loop"):
        assert _edited(monkeypatch, unrelated) == key, unrelated
    for dependency in modules:
        assert _edited(monkeypatch, dependency) != key, dependency


def test_a_kernel_is_keyed_by_the_constants_it_reads(tmp_path, monkeypatch):
    from flexarm.sim.kernel_cache import dependency_digest

    (tmp_path / "kc_constants_probe.py").write_text(
        "import numba\nSCALE = 2.0\n\n@numba.njit\ndef helper(x):\n    return SCALE * x\n\n"
        "@numba.njit\ndef rhs(x, u, w, p):\n    return [helper(v) for v in x]\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    import kc_constants_probe as probe

    key = dependency_digest([probe.rhs])  # SCALE is read by helper, reached from a comprehension
    monkeypatch.setattr(probe, "SCALE", 3.0)
    assert dependency_digest([probe.rhs]) != key
    table = np.zeros(5000)  # in a tuple, a long array (whose repr is abridged) counts whole
    monkeypatch.setattr(probe, "SCALE", (1.0, table))
    key = dependency_digest([probe.rhs])
    table[2500] = 1.0
    assert dependency_digest([probe.rhs]) != key


def test_numba_keys_a_flexarm_function_by_the_modules_it_imports(tmp_path):
    """numba alone keys a cached function by its own file: a kernel whose callee in another
    module changed (the path table's order, 3 -> 5) was loaded compiled against the old
    callee and failed on the new layout. flexarm's stamp covers the file and every flexarm
    module it imports: a callee's edit changes it, an unrelated module's does not."""
    import numba.core.caching as caching

    from flexarm.cachedir import source_stamp

    assert getattr(caching._SourceFileBackedLocatorMixin.get_source_stamp, "flexarm", False)
    package = tmp_path / "flexarm"
    shutil.copytree(SRC / "flexarm", package, ignore=shutil.ignore_patterns("__pycache__"))
    kernel = package / "control" / "path_following_compiled.py"

    def stamp():
        source_stamp.cache_clear()
        from flexarm import cachedir
        cachedir._read.cache_clear()
        return source_stamp(str(kernel), str(package))

    before = stamp()
    with open(package / "reproduce" / "demo.py", "a") as fh:  # imports nothing the kernel uses
        fh.write("\n# edited\n")
    assert stamp() == before
    with open(package / "paths" / "path_compiled.py", "a") as fh:  # a callee of the kernel
        fh.write("\n# edited\n")
    assert stamp() != before
