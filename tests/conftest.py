"""Shared fixtures: seeded random states, the Ge arm, its Pinocchio twin, the studies' quick
reproductions."""

import fcntl
import os
import pickle

import numpy as np
import pytest

from flexarm.models.planar2r import GeTwoLinkArm, PhysicalTwoLink

#: A physically realizable arm (spec liu2018 §10.1: l1 ~ 0.504 m, m2 = 5 kg, lc2 = 0.25 m).
PHYS = PhysicalTwoLink(m1=4.9, m2=5.0, l1=0.504, l2=0.5, lc1=0.25, lc2=0.25, I1=0.1, I2=0.1)


@pytest.fixture
def rng():
    return np.random.default_rng(20261214)


@pytest.fixture(scope="session")
def quick_study(tmp_path_factory):
    """``quick_study(sid) -> (report, context)``: the study's quick reproduction, made once a
    test run (each takes up to minutes) and shared by the tests that read it: its report, the
    files in ``context.out_dir`` and the runs it made (``context.runs``). Read, never modify.

    Shared by the pytest-xdist workers too: the first to ask makes it, under a lock in the
    run's common temporary folder, and pickles it there; the others load it.
    """
    from flexarm.registry import STUDIES
    from flexarm.reproduce.study import StudyContext

    base = tmp_path_factory.getbasetemp()
    root = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base
    done = {}

    def get(sid: str):
        if sid not in done:
            made = root / f"quick_{sid}.pickle"
            with (root / f"quick_{sid}.lock").open("w") as lock:
                fcntl.flock(lock, fcntl.LOCK_EX)
                if made.exists():
                    done[sid] = pickle.loads(made.read_bytes())
                else:
                    (root / f"quick_{sid}").mkdir(exist_ok=True)
                    ctx = StudyContext(root / f"quick_{sid}", quick=True)
                    done[sid] = (STUDIES.get(sid).factory(ctx), ctx)
                    made.write_bytes(pickle.dumps(done[sid]))
        return done[sid]

    return get


@pytest.fixture(scope="session")
def ge_pair():
    """The same physical arm in closed form and in Pinocchio."""
    return GeTwoLinkArm.from_physical(PHYS), PHYS.rigid_arm()


def _flexible_arm_kinetic_energy(arm, q, dq, n_pts=12):
    """T = 1/2 int |r_dot|^2 dm of a FlexibleLinkArm from material-point positions alone.

    Independent of the model's recursion: the planar kinematics of the tangent frames, the
    axial foreshortening ``u(x) = -1/2 int_0^x w'^2`` (when the arm has geometric stiffening)
    by a 2000-interval Simpson rule, Gauss quadrature of the mass on each piece of the shape
    family, and central differences in time (error ~1e-12 relative).
    """
    p = arm.params
    xg, wg = np.polynomial.legendre.leggauss(n_pts)
    rot = lambda a: np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])  # noqa: E731

    def foreshortening(sh, qk, x):
        if not p.geometric_stiffening or qk.size == 0:
            return np.zeros_like(x)
        out = np.empty_like(x)
        for i, xi in enumerate(x):
            t = np.linspace(0.0, xi, 2001)
            f = (qk @ sh.evaluate(t, 1)) ** 2
            out[i] = -0.5 * (xi / 6000.0) * (f[0] + f[-1] + 4 * f[1:-1:2].sum() + 2 * f[2:-1:2].sum())
        return out

    def bodies(q):
        out, root, alpha, c0 = [], np.zeros(2), 0.0, arm.n
        for k, lk in enumerate(p.links):
            sh = lk.shapes()
            qk = q[c0:c0 + lk.n_modes]
            c0 += lk.n_modes
            alpha += q[k]
            ends = getattr(sh, "breakpoints", (0.0, lk.length_m))
            for a, b in zip(ends[:-1], ends[1:], strict=True):
                x = a + 0.5 * (b - a) * (xg + 1)
                pts = root[:, None] + rot(alpha) @ np.vstack([x + foreshortening(sh, qk, x),
                                                              qk @ sh.evaluate(x)])
                out.append(("line", lk.mass_kg / lk.length_m * 0.5 * (b - a) * wg, pts))
            out.append(("rot", p.hub_inertias_kgm2[k], alpha))
            L = np.array([lk.length_m])
            tip = root + rot(alpha) @ np.array([L[0] + foreshortening(sh, qk, L)[0],
                                                qk @ sh.evaluate(L)[:, 0]])
            alpha = alpha + qk @ sh.evaluate(L, 1)[:, 0]
            out.append(("point", p.joint_masses_kg[k] if k < arm.n - 1 else p.payload_mass_kg, tip))
            root = tip
        out.append(("rot", p.payload_inertia_kgm2, alpha))
        return out

    eps = 1e-6
    T = 0.0
    for (kind, m, a), (_, _, b) in zip(bodies(q + eps * dq), bodies(q - eps * dq), strict=True):
        v = (np.asarray(a) - np.asarray(b)) / (2 * eps)
        T += 0.5 * (np.sum(m * np.sum(v**2, axis=0)) if kind == "line" else m * np.sum(v**2))
    return T


@pytest.fixture(scope="session")
def flexible_kinetic_energy():
    """Brute-force kinetic energy of a flexible-link arm (see ``_flexible_arm_kinetic_energy``)."""
    return _flexible_arm_kinetic_energy
