"""Bit-reproducible model construction (drill_env.determinism): canonical eigenvectors of
degenerate clusters, and the same operators on one or two BLAS threads."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from drill_env.determinism import canonical_eigenvectors, dof_groups, eigenvalue_clusters, numerics_record, single_thread_blas


def _symmetric_with_pair(n=7, seed=0):
    rng = np.random.default_rng(seed)
    q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    lam = np.array([1.0, 2.0, 2.0, 3.0, 5.0, 5.0, 5.0])[:n]
    return q, lam, (q * lam) @ q.T


def test_clusters_group_equal_eigenvalues():
    groups = eigenvalue_clusters([1.0, 2.0, 2.0 + 1e-12, 3.0, 5.0, 5.0, 5.0 * (1 + 1e-10)])
    assert [g.tolist() for g in groups] == [[0], [1, 2], [3], [4, 5, 6]]
    assert [g.tolist() for g in eigenvalue_clusters([1.0, 1.0 + 1e-6])] == [[0], [1]]


def test_canonical_basis_depends_only_on_the_eigenspaces():
    q, lam, a = _symmetric_with_pair()
    rng = np.random.default_rng(1)
    rotated = q.copy()
    for idx in ([1, 2], [4, 5, 6]):  # an arbitrary orthogonal mixing inside each cluster, and sign flips
        r, _ = np.linalg.qr(rng.standard_normal((len(idx), len(idx))))
        rotated[:, idx] = q[:, idx] @ r
    rotated[:, 0] *= -1.0
    c1 = canonical_eigenvectors(lam, q)
    c2 = canonical_eigenvectors(lam, rotated)
    np.testing.assert_allclose(c1, c2, rtol=0, atol=1e-13)
    # still orthonormal eigenvectors
    np.testing.assert_allclose(c1.T @ c1, np.eye(len(lam)), atol=1e-13)
    np.testing.assert_allclose(a @ c1, c1 * lam, atol=1e-12)
    # sign rule: the largest entry of every column is positive
    assert np.all(c1[np.argmax(np.abs(c1), axis=0), np.arange(c1.shape[1])] > 0)


def test_canonical_basis_with_a_mass_matrix():
    rng = np.random.default_rng(3)
    n = 6
    l = rng.standard_normal((n, n)) + n * np.eye(n)
    m = l @ l.T
    import scipy.linalg as sla

    _, lam, a0 = _symmetric_with_pair(n, seed=2)
    # K = M^(1/2) A0 M^(1/2) has the eigenvalues of A0 with M-orthonormal vectors
    w, u = np.linalg.eigh(m)
    half = (u * np.sqrt(w)) @ u.T
    k = half @ a0 @ half
    lam_k, vec = sla.eigh(k, m)
    c = canonical_eigenvectors(lam_k, vec, m)
    np.testing.assert_allclose(c.T @ m @ c, np.eye(n), atol=1e-11)
    np.testing.assert_allclose(k @ c, m @ c * lam_k, atol=1e-9)
    mixed = vec.copy()
    mixed[:, [1, 2]] = vec[:, [1, 2]] @ np.array([[0.6, -0.8], [0.8, 0.6]])
    np.testing.assert_allclose(canonical_eigenvectors(lam_k, mixed, m), c, atol=1e-11)


def test_bad_shapes_are_named():
    with pytest.raises(ValueError, match="vectors must be"):
        canonical_eigenvectors([1.0, 2.0], np.eye(3))
    with pytest.raises(ValueError, match="eigenvalues must be 1-D"):
        eigenvalue_clusters(np.eye(2))


def test_the_string_has_lateral_pairs_and_they_are_canonical():
    from drill_env.config import khulief2007
    from drill_env.dynamics import StringDynamics

    modes = StringDynamics(khulief2007()).modes
    pairs = [g for g in eigenvalue_clusters(modes.eigenvalues_rad2_s2) if g.size == 2]
    assert len(pairs) >= 5  # the two lateral planes of a round string
    groups = dof_groups(modes.model.free_dof_names)
    again = canonical_eigenvectors(modes.eigenvalues_rad2_s2, modes.shapes, modes.model.M.toarray(), groups=groups)
    np.testing.assert_allclose(again, modes.shapes, rtol=0, atol=1e-12)
    # each vector of a pair moves one bending plane only (the probes are taken plane by plane)
    plane_y, plane_z = groups[1], groups[2]
    for g in pairs:
        for j in g:
            y = np.abs(modes.shapes[plane_y, j]).max()
            z = np.abs(modes.shapes[plane_z, j]).max()
            assert min(y, z) <= 1e-9 * max(y, z)


def test_single_thread_blas_is_restored():
    from threadpoolctl import threadpool_info

    before = [i["num_threads"] for i in threadpool_info()]
    with single_thread_blas():
        assert all(i["num_threads"] == 1 for i in threadpool_info())
    assert [i["num_threads"] for i in threadpool_info()] == before


def test_numerics_record_names_versions_and_threads():
    rec = numerics_record()
    assert rec["packages"]["numpy"] == np.__version__
    assert "OPENBLAS_NUM_THREADS" in rec["thread_variables"]
    assert rec["blas"] and all("num_threads" in b for b in rec["blas"])
    json.dumps(rec)


_OPERATORS = r"""
import hashlib, sys
import numpy as np
from drill_env.config import khulief2007
from drill_env.envs.batch import scenario_config
from drill_env.dynamics import StringDynamics, SimulationOptions
from drill_env.reduced import ReducedOrderSimulator
cfg = scenario_config(khulief2007(), 3000.0)
sim = ReducedOrderSimulator(StringDynamics(cfg, SimulationOptions()))
h = hashlib.sha256()
h.update(np.ascontiguousarray(sim.basis).tobytes())
ops = sim.kernel_operators
for a in (ops() if callable(ops) else ops):
    if isinstance(a, np.ndarray):
        h.update(np.ascontiguousarray(a).tobytes())
print(h.hexdigest())
"""


def test_operators_are_the_same_on_one_and_two_blas_threads():
    digests = []
    for threads in ("1", "2"):
        env = dict(os.environ, OPENBLAS_NUM_THREADS=threads, OMP_NUM_THREADS=threads)
        out = subprocess.run([sys.executable, "-c", _OPERATORS], env=env, capture_output=True, text=True,
                             timeout=600)
        assert out.returncode == 0, out.stderr[-2000:]
        digests.append(out.stdout.strip().splitlines()[-1])
    assert digests[0] == digests[1]
