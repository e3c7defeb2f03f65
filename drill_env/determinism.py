"""Bit-reproducible model construction: one BLAS thread, canonical eigenvectors, a record.

The string model's modes, reduced basis and ETD2 operators are built with dense linear
algebra (LAPACK's symmetric eigensolver, matrix products, ``expm``).  OpenBLAS splits large
products over its threads and the summation order, hence the round-off, depends on how many
there are; a stick-slip rollout amplifies a round-off difference in its operators into a
different run (the tuned Z-Torque on a 3000 m string: SSI 0.051 with one BLAS thread
against 0.245 with two, before this module).  So:

* :func:`single_thread_blas` pins the BLAS and OpenMP pools of this process to one thread
  for the duration of a block (``threadpoolctl``) and restores them afterwards; the model
  builders run under it, whatever ``OPENBLAS_NUM_THREADS`` / ``OMP_NUM_THREADS`` say.
* :func:`canonical_eigenvectors` makes an eigenvector basis a function of the eigenspaces
  alone: inside a cluster of (numerically) equal eigenvalues, such as the two lateral planes
  of a round string, the solver may return any rotation of the pair, and which one depends
  on round-off; the canonical basis projects fixed probe vectors onto the cluster's space and
  orthonormalises them (Gram-Schmidt, positive diagonal), and every vector's sign is fixed
  by its largest entry.
* :func:`numerics_record` says what the numbers were made with (versions, BLAS libraries
  and their thread counts, the thread variables), for a benchmark's ``results.json``.

Results are then the same on any thread count; across machines they can still differ where
a library picks its kernels by CPU model (OpenBLAS ``DYNAMIC_ARCH``), which the record names
(``blas[].architecture``).
"""

from __future__ import annotations

import contextlib
import functools
import os
import platform
import sys

import numpy as np

THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS",
                    "OMP_WAIT_POLICY", "OPENBLAS_CORETYPE")
"""Environment variables that set thread counts or kernel choices (recorded as they are)."""


@contextlib.contextmanager
def single_thread_blas():
    """Run the block with the BLAS and OpenMP thread pools limited to one thread (restored
    afterwards).  Nested use is cheap."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        yield


def with_single_thread_blas(func):
    """Decorator: ``func`` runs under :func:`single_thread_blas`."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        with single_thread_blas():
            return func(*args, **kwargs)

    return wrapper


def _probe_vectors(n: int, k: int) -> np.ndarray:
    """k fixed probe vectors of length n (a fixed-seed normal draw: generic, so that no probe is
    orthogonal to a cluster's space by symmetry)."""
    return np.random.default_rng(20070501).standard_normal((n, k))


def _fix_signs(vec: np.ndarray) -> np.ndarray:
    """Each column's sign chosen so that its entry of largest magnitude is positive (the first
    of equal magnitudes within 1e-12 relative, so that symmetric entries do not flip it)."""
    mag = np.abs(vec)
    peak = mag.max(axis=0, keepdims=True)
    first = np.argmax(mag >= peak * (1.0 - 1e-12), axis=0)
    signs = np.sign(vec[first, np.arange(vec.shape[1])])
    signs[signs == 0] = 1.0
    return vec * signs


def eigenvalue_clusters(eigenvalues, rtol: float = 1e-9) -> list[np.ndarray]:
    """Index groups of consecutive (sorted) eigenvalues that are equal to ``rtol`` relative to the
    larger magnitude, or near zero to 1e-12 of the spectrum's largest magnitude (rigid motions)."""
    lam = np.asarray(eigenvalues, dtype=float)
    if lam.ndim != 1:
        raise ValueError(f"eigenvalues must be 1-D, got shape {lam.shape}")
    if lam.size == 0:
        return []
    floor = 1e-12 * float(np.max(np.abs(lam)))
    groups, start = [], 0
    for i in range(1, lam.size):
        gap = abs(lam[i] - lam[i - 1])
        if gap > max(rtol * max(abs(lam[i]), abs(lam[i - 1])), floor):
            groups.append(np.arange(start, i))
            start = i
    groups.append(np.arange(start, lam.size))
    return groups


def _cluster_basis(coords: np.ndarray, k: int) -> np.ndarray:
    """k orthonormal columns (k, k) from candidate coordinates (k, p), taken in order by
    Gram-Schmidt (twice), skipping candidates whose remainder is below 1e-6 of the largest."""
    scale = float(np.max(np.linalg.norm(coords, axis=0))) if coords.size else 0.0
    q = []
    for j in range(coords.shape[1]):
        c = coords[:, j].copy()
        for _ in range(2):
            for u in q:
                c -= u * float(u @ c)
        norm = float(np.sqrt(c @ c))
        if norm > 1e-6 * scale:
            q.append(c / norm)
            if len(q) == k:
                break
    if len(q) < k:
        raise ValueError("canonical_eigenvectors: the probes do not span an eigenvalue cluster")
    return np.array(q).T


def canonical_eigenvectors(eigenvalues, vectors, mass=None, rtol: float = 1e-9, groups=None) -> np.ndarray:
    """The eigenvectors ``vectors`` (columns, mass-orthonormal: V^T M V = I; ``mass`` None: M = I)
    of the sorted ``eigenvalues``, in a basis that depends only on the eigenspaces: in every
    cluster of k equal eigenvalues (:func:`eigenvalue_clusters`) the columns are replaced by the
    M-orthonormalised projections of fixed probe vectors onto the cluster's space, and every
    column's sign is fixed (:func:`_fix_signs`).  ``groups``: index arrays of DOFs that belong
    together (an axis, a bending plane); the probes are then supported on one group each and
    taken group by group, so that a cluster spanned by motions of separate groups (the two
    lateral planes of a round string, the rigid motions of a free string) gets one vector per
    group, each moving that group only.  Still M-orthonormal eigenvectors."""
    lam = np.asarray(eigenvalues, dtype=float)
    vec = np.array(vectors, dtype=float, copy=True)
    if vec.ndim != 2 or vec.shape[1] != lam.shape[0]:
        raise ValueError(f"vectors must be (n, {lam.shape[0]}) for {lam.shape[0]} eigenvalues, got {vec.shape}")
    n = vec.shape[0]
    for idx in eigenvalue_clusters(lam, rtol):
        k = idx.size
        if k == 1:
            continue
        v = vec[:, idx]
        base = _probe_vectors(n, k)
        if groups is None:
            probes = base
        else:
            cols = []
            for j in range(k):  # probe-major: one probe of every group, then the next
                for g in groups:
                    p = np.zeros(n)
                    p[g] = base[g, j]
                    cols.append(p)
            probes = np.array(cols).T
        mp = probes if mass is None else mass @ probes
        vec[:, idx] = v @ _cluster_basis(v.T @ mp, k)
    return _fix_signs(vec)


def dof_groups(dof_names) -> list[np.ndarray]:
    """The DOF groups of a string's free DOFs for :func:`canonical_eigenvectors`: axial (u), the
    two bending planes (v with theta_z, w with theta_y) and torsion (phi)."""
    names = np.asarray(dof_names)
    out = [np.flatnonzero(np.isin(names, members)) for members in (("u",), ("v", "theta_z"), ("w", "theta_y"),
                                                                    ("phi",))]
    return [g for g in out if g.size]


def _version(module: str) -> str | None:
    try:
        from importlib.metadata import version

        return version(module)
    except Exception:  # noqa: BLE001 - not installed, or no metadata
        return None


def numerics_record() -> dict:
    """What this process computes with: Python, platform, package versions, the BLAS/OpenMP
    libraries numpy and scipy loaded (``threadpoolctl``: API, version, threads, CPU kernels),
    torch's thread counts when torch is loaded, and the thread variables as set."""
    from threadpoolctl import threadpool_info

    blas = [{k: info.get(k) for k in ("user_api", "internal_api", "version", "num_threads", "architecture",
                                      "threading_layer", "prefix")} for info in threadpool_info()]
    record = {
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "machine": platform.machine(),
        "packages": {name: _version(name) for name in ("drill_env", "numpy", "scipy", "numba", "gymnasium",
                                                        "stable_baselines3", "sb3_contrib", "torch",
                                                        "threadpoolctl")},
        "blas": blas,  # the process's pools as set; the model builders run on one thread regardless
        "model_construction_blas_threads": 1,
        "thread_variables": {name: os.environ.get(name) for name in THREAD_VARIABLES},
    }
    torch = sys.modules.get("torch")
    if torch is not None:
        record["torch_threads"] = {"intra_op": torch.get_num_threads(), "inter_op": torch.get_num_interop_threads()}
    return record


__all__ = ["THREAD_VARIABLES", "canonical_eigenvectors", "dof_groups", "eigenvalue_clusters", "numerics_record",
           "single_thread_blas", "with_single_thread_blas"]
