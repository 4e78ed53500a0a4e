"""The compiled kernel's pieces against their plain definitions.

The kernel's contact length takes the gear set's constants precomputed and its
products run four columns at a time; both must give what the plain formulas give:
the contact length bit for bit (the same operations on the same values), the
Woodbury solve the dense solution of ``(A + Σ k_m W_m W_mᵀ) x = b``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from planetary_twin.dynamics import kernels
from planetary_twin.model import mesh


@pytest.mark.parametrize("tan_bb", [0.0, 0.2679, 1.3])  # spur, ~15° (bundled), steep
def test_contact_length_with_precomputed_constants_is_the_model_s_bit_for_bit(tan_bb):
    pitch, width = 0.01178, 0.044
    cos_bb = 1.0 / math.sqrt(1.0 + tan_bb * tan_bb)
    s_start, s_end = 0.0021, 0.0204
    span = width * tan_bb
    inv_tan = 1.0 / tan_bb if span > 0.0 else 0.0
    rng = np.random.default_rng(7)
    # positions over many pitches, far from 0 (the clock grows), and lines exactly on
    # a limit or a pitch away from one
    s0 = np.concatenate(
        [
            rng.uniform(-50 * pitch, 50 * pitch, 4000),
            1e3 + rng.uniform(0, pitch, 1000),
            [s_start, s_end, s_start - span, s_end - span, s_start + pitch, s_end - 3 * pitch],
        ]
    )
    for s in s0:
        want = mesh.contact_length(s, pitch, s_start, s_end, width, tan_bb, cos_bb)
        got = kernels._contact_length_of(
            s, pitch, 1.0 / pitch, span, inv_tan, s_start, s_end, width, cos_bb
        )
        assert got == want, (s, got, want)  # bit for bit, not approximately
    # and it is the contact length: on average ε_α-like (zone length / pitch lines)
    mean = np.mean(
        [
            kernels._contact_length_of(
                s, pitch, 1.0 / pitch, span, inv_tan, s_start, s_end, width, cos_bb
            )
            for s in rng.uniform(0, pitch, 20000)
        ]
    )
    assert mean == pytest.approx((s_end - s_start) / pitch * width / cos_bb, rel=0.01)


@pytest.mark.parametrize("dominant", [True, False])
def test_woodbury_solve_is_the_dense_solution(dominant):
    """``_solve`` with Z = A⁻¹ W, S = Wᵀ Z from ``_prepare``: (A + Σ k W Wᵀ)⁻¹ b, with and
    without partial pivoting of the capacitance system (not diagonally dominant when
    the meshes are far stiffer than A)."""
    rng = np.random.default_rng(3 if dominant else 4)
    ndof, nm = 21, 8
    a = np.diag(rng.uniform(5.0, 9.0, ndof)) + 0.3 * rng.standard_normal((ndof, ndof))
    w_idx = np.array([rng.choice(ndof, 6, replace=False) for _ in range(nm)], dtype=np.int64)
    w_val = rng.standard_normal((nm, 6))
    kk = rng.uniform(0.1, 0.5, nm) if dominant else rng.uniform(50.0, 200.0, nm)
    kk[2] = 0.0  # a mesh out of contact
    b = rng.standard_normal(ndof)
    a_inv_t = np.ascontiguousarray(np.linalg.inv(a).T)
    z_cols = np.zeros((nm, ndof))
    s_mat = np.zeros((nm, nm))
    kernels._prepare(a_inv_t, w_val, w_idx, z_cols, s_mat)
    cap = np.zeros((nm, nm + 1))
    out = np.zeros(ndof)
    kernels._solve(a_inv_t, b, kk, w_val, w_idx, z_cols, s_mat, cap, np.zeros(ndof), out)
    dense = a.copy()
    for m in range(nm):
        wm = np.zeros(ndof)
        wm[w_idx[m]] = w_val[m]
        dense += kk[m] * np.outer(wm, wm)
    off = np.abs(np.eye(nm) + kk[:, None] * s_mat)
    diag = np.diag(off).copy()
    np.fill_diagonal(off, 0.0)
    assert bool(np.all(off.sum(axis=1) < diag)) == dominant  # the branch meant
    want = np.linalg.solve(dense, b)
    assert np.max(np.abs(out - want)) <= 1e-11 * np.max(np.abs(want))
