"""Small dense linear algebra without library overhead: the matrix exponential of one matrix or a stack, and the observer's pole placement.

On a busy machine scipy's ``expm`` of a 7x7 matrix takes milliseconds instead of 35 us (its
Pade step calls the threaded OpenBLAS, whose threads wait for a core; measured here 2.2 ms
against 0.035 ms with ``OPENBLAS_NUM_THREADS=1``). :func:`expm_stack` uses numpy's matmul and
solve, unaffected (0.14 ms either way), and takes a stack of matrices at once, so the loop's
sample maps (:meth:`forcepos.loop.Loop.flow_map`), the plant's zero-order hold and the
stepper's tables all use it.
"""

from __future__ import annotations

import functools
import math
from collections import Counter

import numpy as np
from scipy.linalg.lapack import dgebal, dgeqrf, dorgqr

__all__ = ["balance", "expm", "expm_stack", "flow_map", "zoh", "place_yt"]


def balance(G: np.ndarray) -> tuple[float, np.ndarray]:
    """Diagonal balancing (LAPACK gebal, no permutation), ``G_b = D^-1 G D``: ``(||G_b||_inf,
    diag(D))``, the scale factors powers of 2. The stepper's remainder bounds use
    ``|e_h G^k z| <= D_hh ||G_b||^k |D^-1 z|_inf``; :func:`expm` exponentiates ``G_b``.

    Parameters
    ----------
    G : ndarray, shape (d, d)
        A real square matrix (a flow, 1/s).
    """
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

    Parameters
    ----------
    A : ndarray, shape (d, d)
        A real square matrix (dimensionless: a flow times a time).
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

    Parameters
    ----------
    A : ndarray, shape (..., d, d)
        The matrices, real.
    scale : ndarray, shape (..., d), optional
        Balancing scale factors of each matrix (powers of 2, from :func:`balance`); ``None``:
        unbalanced.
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


# ----------------------------------------------------------------------------- pole placement
def _complement(M: np.ndarray, keep: bool = False) -> np.ndarray:
    """The last columns of the complete QR factor of a real ``M`` (n, k): an orthonormal basis
    of the complement of its range (LAPACK geqrf and orgqr, as scipy.linalg.qr's
    ``mode="full"`` and numpy's ``mode="complete"``, without their wrappers' overhead);
    ``keep``: the whole factor."""
    n, k = M.shape
    qr, tau, _, info = dgeqrf(M)
    full = np.zeros((n, n))
    full[:, :k] = qr
    q, _, info2 = dorgqr(full, tau)
    if info or info2:  # pragma: no cover - only on invalid arguments
        raise RuntimeError(f"LAPACK QR failed (info = {info}, {info2})")
    return q if keep else q[:, k:]


def _top_singular_pair(M: np.ndarray):
    """``(sigma_1, sigma_2, u, v)`` of a real 2x2 ``M``, ``M v = sigma_1 u`` (the pair up to
    a common sign), in closed form from the eigenvalues of ``M^T M``."""
    a = M[0, 0] * M[0, 0] + M[1, 0] * M[1, 0]
    b = M[0, 0] * M[0, 1] + M[1, 0] * M[1, 1]
    c = M[0, 1] * M[0, 1] + M[1, 1] * M[1, 1]
    half = 0.5 * (a - c)
    root = math.hypot(half, b)
    big = 0.5 * (a + c) + root
    det = abs(M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0])
    s1 = math.sqrt(big)
    s2 = det / s1 if s1 > 0 else 0.0
    # the eigenvector of M^T M for `big`: the better conditioned of its two expressions
    v = (b, big - a) if abs(big - a) >= abs(big - c) else (big - c, b)
    norm = math.hypot(*v)
    if norm == 0.0:  # M^T M = sigma^2 I
        v = (1.0, 0.0)
    else:
        v = (v[0] / norm, v[1] / norm)
    v = np.array(v)
    u = M @ v / s1 if s1 > 0 else np.array([1.0, 0.0])
    return s1, s2, u, v


@functools.cache
def _yt_order(n: int, nb_real: int) -> tuple:
    """The pairs (i, j) of one Tits-Yang sweep over ``n`` poles, the first ``nb_real`` real and
    then conjugate pairs, in the order of scipy's ``_YT_loop`` (YT, IEEE edition p. 1442)."""
    hnb = nb_real // 2
    order = [(nb_real, 1)] if nb_real > 0 else []
    r_comp = range(nb_real + 1, n + 1, 2)

    def complex_pairs(knv=True):  # KNV0 on a lone real pole, then each complex pair
        if knv and hnb == 0 and nb_real > 0:
            order.append((1, 1))
        order.extend((r, r + 1) for r in r_comp)

    order.extend((2 * r, 2 * r + 1) for r in range(1, hnb + nb_real % 2))  # step 1.a
    complex_pairs(knv=False)  # 1.b
    order.extend((2 * r - 1, 2 * r) for r in range(1, hnb + 1))  # 1.c
    complex_pairs()  # 1.d
    for j in range(2, hnb + nb_real % 2):  # 2.a
        order.extend((i, i + j) for i in range(1, hnb + 1))
    complex_pairs()  # 2.b
    for j in range(2, hnb + nb_real % 2):  # 2.c
        order.extend(
            (i, i + j if i + j <= nb_real else i + j - nb_real) for i in range(hnb + 1, nb_real + 1)
        )
    complex_pairs()  # 2.d
    order.extend((i, i + hnb) for i in range(1, hnb + 1))  # 3.a
    complex_pairs()  # 3.b
    return tuple((i - 1, j - 1) for i, j in order)


def place_yt(A: np.ndarray, B: np.ndarray, poles) -> np.ndarray:
    """``K`` with ``eig(A - B K) = poles``: one sweep of Tits and Yang's robust placement.

    The computation of ``scipy.signal.place_poles(A, B, poles, method="YT", maxiter=1)``
    (Kautsky-Nichols-Van Dooren's eigenvector spaces, then one sweep of YT's rank-2 updates
    that enlarge the eigenvector matrix's determinant), step for step, for ``B`` of two
    independent columns (the observer's two measurements); without scipy's checks and
    generality it is faster (0.47 ms against 2.2 ms for the observer, n = 4). Tests compare the
    gains with scipy's. A caller checks the placed poles.

    Parameters
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, 2)
    poles : array_like, shape (n,)
        Real, or complex-conjugate pairs; none repeated more than ``m`` times.

    Returns
    -------
    ndarray, shape (2, n)
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    n, m = B.shape
    if A.shape != (n, n) or m != 2 or n < 3:
        raise ValueError(
            f"place_yt needs A of shape (n, n) and B of shape (n, 2) of rank 2, n >= 3; got "
            f"shapes {A.shape} and {B.shape}"
        )
    poles = np.asarray(poles, dtype=complex)
    real = np.sort(poles[poles.imag == 0].real)
    pairs = []
    for p in np.sort(poles[poles.imag < 0]):
        pairs.extend((p, np.conj(p)))
    poles = np.concatenate([real.astype(complex), np.array(pairs, dtype=complex)])
    if poles.shape != (n,):
        raise ValueError(f"poles must be {n} numbers, real or in conjugate pairs; got {poles!r}")
    if max(Counter(poles.tolist()).values()) > m:
        raise ValueError(f"no pole may be repeated more than rank(B) = {m} times; got {poles!r}")
    qr, tau, _, info = dgeqrf(B)
    z = np.triu(qr[:m])
    if info or abs(z[1, 1]) <= n * np.finfo(float).eps * abs(z[0, 0]):
        raise ValueError(f"B must have two independent columns (rank 2); got {B!r}")
    u = _complement(B, keep=True)
    u0, u1 = u[:, :m], u[:, m:]
    # KNV step A: the space each pole's eigenvector may take, the null space of
    # u1^T (A - p I), from a complete QR of its transpose (real poles in real arithmetic)
    nb_real = len(real)
    ker = [None] * n
    X = np.empty((n, n))
    uA = (u1.T @ A).T
    for j in range(nb_real):
        kj = _complement(uA - real[j] * u1)
        xj = kj.sum(axis=1)
        ker[j], X[:, j] = kj, xj / math.sqrt(xj @ xj)
    for j in range(nb_real, n, 2):
        space = uA - poles[j] * u1
        kj = np.linalg.qr(space, mode="complete")[0][:, n - m :]
        xj = kj.sum(axis=1)
        xj = xj / np.linalg.norm(xj)
        ker[j] = ker[j + 1] = kj
        X[:, j], X[:, j + 1] = xj.real, xj.imag
    root2 = math.sqrt(2.0)
    every = np.arange(n)
    for i, j in _yt_order(n, nb_real):  # one YT sweep
        if i == j:  # KNV0 on the one real pole
            q = _complement(X[:, every != j])[:, -1]
            yj = ker[j] @ (ker[j].T @ q)
            if np.abs(yj).max() > 1e-8:  # scipy: not allclose(yj, 0)
                X[:, j] = yj / math.sqrt(yj @ yj)
            continue
        Q = _complement(X[:, (every != i) & (every != j)])
        uu, vv = Q[:, -2], Q[:, -1]
        if i < nb_real:
            W = np.outer(uu, vv)
            W -= W.T
            Mij = ker[i].T @ W @ ker[j]
            s1, s2, mu, nu = _top_singular_pair(Mij)
            pair = np.concatenate([X[:, i], X[:, j]])
            if abs(s1 - s2) > 1e-8 + 1e-5 * abs(s2):  # scipy: not allclose(sm[0], sm[1])
                kmn = np.concatenate([ker[i] @ mu, ker[j] @ nu])
                new = kmn * (kmn @ pair)
            else:  # nearly equal singular values: both pairs, from the SVD itself
                um, _, vm = np.linalg.svd(Mij)
                zero = np.zeros(ker[i].shape)
                kij = np.block([[ker[i], zero], [zero, ker[j]]])
                kmn = kij @ np.vstack([um[:, :2], vm[:2].T])
                new = kmn @ (kmn.T @ pair)
                kmn = kmn[:, 0]
            if np.abs(new).max() > 1e-8:  # scipy: not allclose(new, 0)
                new = root2 * new / math.sqrt(new @ new)
            else:
                new = kmn
            X[:, i], X[:, j] = new[:n], new[n:]
        else:
            w = root2 * uu + 1j * root2 * vv
            kij = ker[i]
            M = np.outer(w, w.conj())
            M = kij.conj().T @ (M - M.T) @ kij
            e_val, e_vec = np.linalg.eig(M)
            order = np.argsort(np.abs(e_val))
            big, second = abs(e_val[order[-1]]), abs(e_val[order[-2]])
            if abs(big - second) > 1e-8 + 1e-5 * second:  # scipy: not allclose
                kmu = kij @ e_vec[:, order[-1]][:, None]
            else:
                kmu = kij @ e_vec[:, order[[-1, -2]]]
            new = kmu @ (kmu.conj().T @ (X[:, i] + 1j * X[:, j]))
            if np.abs(new).max() > 1e-8:
                new = new / np.linalg.norm(new)
            else:
                new = kmu[:, 0]
            X[:, i], X[:, j] = new.real, new.imag
    if nb_real < n:  # Re/Im columns back to the conjugate eigenvectors
        X = X.astype(complex)
        for k in range(nb_real, n, 2):
            re, im = X[:, k].copy(), X[:, k + 1].copy()
            X[:, k], X[:, k + 1] = re - 1j * im, re + 1j * im
    else:
        poles = real
    try:
        M = np.linalg.solve(X.T, poles[:, None] * X.T).T
        K = np.linalg.solve(z, u0.T @ (M - A))
    except np.linalg.LinAlgError as err:
        raise ValueError(f"the poles {poles!r} cannot be placed: {err}") from None
    return -np.real(K)


def flow_map(G: np.ndarray, T: float) -> np.ndarray:
    """``expm(G T)``: the exact flow of ``dz/dt = G z`` over ``T`` seconds.

    Computed on the active block only: the states that move (nonzero rows of ``G``) and the
    constant ones they read (held inputs), in their order; the other states keep their values.
    For the report's sampled loop this is the zero-order hold of the plant,
    ``expm([[A, B], [0, 0]] T)``, exactly as :meth:`forcepos.Plant.zoh` forms it.

    Parameters
    ----------
    G : ndarray, shape (d, d)
        The flow of ``dz/dt = G z`` (1/s).
    T : float
        The time (s) to flow over.
    """
    G = np.asarray(G, dtype=float)
    return _flow_map(G.shape[0], G.tobytes(), float(T)).copy()


@functools.lru_cache(maxsize=64)
def _flow_map(d: int, G_bytes: bytes, T: float) -> np.ndarray:
    """:func:`flow_map` of the ``d x d`` matrix with these bytes, kept by the exact matrix and
    period: an explorer's move changes gains, which enter the jump, and rarely the flow."""
    G = np.frombuffer(G_bytes).reshape(d, d)
    E = np.eye(d)
    moving = np.flatnonzero(np.any(G != 0.0, axis=1))
    if moving.size:
        active = np.union1d(moving, np.flatnonzero(np.any(G[moving] != 0.0, axis=0)))
        E[np.ix_(active, active)] = expm(G[np.ix_(active, active)] * T)
    return E


def zoh(A: np.ndarray, B: np.ndarray, T: float):
    """The exact zero-order hold of ``dx/dt = A x + B u`` over ``T`` seconds (``u`` held).

    ``[[Phi, Gamma], [0, I]] = expm([[A, B], [0, 0]] T)`` (:func:`expm`): ``x(T) = Phi x(0) +
    Gamma u``.

    Parameters
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    T : float
        The hold's duration (s).

    Returns
    -------
    Phi : ndarray, shape (n, n)
    Gamma : ndarray, shape (n, m)
    """
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    E = expm(M * T)
    return E[:n, :n], E[:n, n:]
