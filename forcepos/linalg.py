"""Small dense linear algebra on numpy's own routines: the matrix exponential of one matrix or a stack.

On a busy machine scipy's ``expm`` of a 7x7 matrix takes milliseconds instead of 35 us (its
Pade step calls the threaded OpenBLAS, whose threads wait for a core; measured here 2.2 ms
against 0.035 ms with ``OPENBLAS_NUM_THREADS=1``). :func:`expm_stack` uses numpy's matmul and
solve, unaffected (0.14 ms either way), and takes a stack of matrices at once, so the loop's
sample maps (:meth:`forcepos.loop.Loop.flow_map`), the plant's zero-order hold and the
stepper's tables all use it.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg.lapack import dgebal

__all__ = ["balance", "expm", "expm_stack"]


def balance(G: np.ndarray) -> tuple[float, np.ndarray]:
    """Diagonal balancing (LAPACK gebal, no permutation), ``G_b = D^-1 G D``: ``(||G_b||_inf,
    diag(D))``, the scale factors powers of 2. The stepper's remainder bounds use
    ``|e_h G^k z| <= D_hh ||G_b||^k |D^-1 z|_inf``; :func:`expm` exponentiates ``G_b``."""
    Gb, _, _, scale, info = dgebal(G, permute=0, scale=1)
    if info != 0:  # pragma: no cover - gebal fails only on invalid arguments
        raise RuntimeError(f"LAPACK dgebal failed (info = {info})")
    return float(np.abs(Gb).sum(axis=1).max()), scale


def expm(A: np.ndarray) -> np.ndarray:
    """``e^A`` of one square matrix: balanced (LAPACK gebal, no permutation, powers of 2), then
    :func:`expm_stack`.

    The balancing is what makes it accurate for the stiff contact mode: the zero-order hold of
    the plant over 10 ms against a 50-digit reference, relative to its largest entry, is
    1e-18 / 2e-15 / 9e-15 at k_E = 1e5 / 1e7 / 1e9 N/m (scipy.linalg.expm 2e-15 / 4e-14 /
    6e-14; without the balancing 4e-13 / 2e-9 / 2e-7).
    """
    A = np.asarray(A, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f"A must be a square matrix; got shape {A.shape}")
    return expm_stack(A, balance(A)[1])


_PADE13 = (
    64764752532480000.0,
    32382376266240000.0,
    7771770303897600.0,
    1187353796428800.0,
    129060195264000.0,
    10559470521600.0,
    670442572800.0,
    33522128640.0,
    1323241920.0,
    40840800.0,
    960960.0,
    16380.0,
    182.0,
    1.0,
)
_THETA13 = 5.371920351148152  # the 1-norm up to which Pade [13/13] is exact to double precision


def expm_stack(A: np.ndarray, scale: np.ndarray | None = None) -> np.ndarray:
    """``e^A`` for a stack of matrices ``A`` (..., d, d): scaling and squaring with the
    [13/13] Pade approximant (Higham 2005, the method of scipy.linalg.expm), vectorized.

    ``scale`` (..., d), powers of 2 from :func:`balance`: ``e^A = D e^{D^-1 A D} D^-1`` is
    computed on the balanced matrices (exactly the same numbers scaled), whose small norm needs
    few squarings (a stiff barrier's ``k_E / m_e`` would otherwise cost digits). numpy's own
    linear algebra only: on a busy machine scipy's threaded LAPACK takes milliseconds for one
    small solve.
    """
    A = np.asarray(A, dtype=float)
    shape = A.shape
    d = shape[-1]
    A = A.reshape(-1, d, d)
    if scale is not None:
        scale = np.asarray(scale, dtype=float).reshape(-1, d)
        A = A / scale[:, :, None] * scale[:, None, :]  # D^-1 A D
    norms = np.abs(A).sum(axis=1).max(axis=1)  # 1-norms
    with np.errstate(divide="ignore"):
        s = np.maximum(0, np.ceil(np.log2(norms / _THETA13))).astype(int)
    s[~np.isfinite(norms)] = 0
    X = A / (2.0**s)[:, None, None]
    b = _PADE13
    eye = np.eye(d)
    X2 = X @ X
    X4 = X2 @ X2
    X6 = X4 @ X2
    U = X @ (
        X6 @ (b[13] * X6 + b[11] * X4 + b[9] * X2) + b[7] * X6 + b[5] * X4 + b[3] * X2 + b[1] * eye
    )
    V = X6 @ (b[12] * X6 + b[10] * X4 + b[8] * X2) + b[6] * X6 + b[4] * X4 + b[2] * X2 + b[0] * eye
    R = np.linalg.solve(V - U, V + U)
    for k in range(int(s.max()) if len(s) else 0):
        more = s > k
        R[more] = R[more] @ R[more]
    if scale is not None:
        R = R * scale[:, :, None] / scale[:, None, :]  # D e^{...} D^-1
    return R.reshape(shape)
