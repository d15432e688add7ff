"""Tensor algebra of the reduced forms: the n-mode unfolding and the n-mode product (paper §3.1's ×_n).

For B of shape (I_1, ..., I_N): the unfolding B_(n) lays the mode-n fibres out as the columns of an
(I_n, ∏_{k≠n} I_k) matrix, and B ×_n M (M of shape (J, I_n)) multiplies every mode-n fibre by M. Method 1 (HOSVD),
Method 2 (fast adaption), the SN/NN transforms, refinement and learning in the reduced form are all written with
these three functions, which is why they live apart from any of those algorithms; so do the helpers they share: the
Kronecker product of small vectors and the QR that makes a reduced form's bases orthonormal.

References
----------
L. De Lathauwer, B. De Moor, J. Vandewalle, "A multilinear singular value decomposition", SIAM J. Matrix Anal.
Appl. 21(4), 2000 (the n-mode unfolding and the n-mode product).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from fuzzy_q_ros.errors import FuzzyQError

RANK_TOLERANCE = 1e-12
"""A Gram matrix whose smallest Cholesky pivot² is below this times its largest diagonal is called singular; a QR
factor whose smallest diagonal is below this times its largest, rank deficient."""


def unfold(tensor: np.ndarray, mode: int) -> np.ndarray:
    """The n-mode unfolding B_(n), shape (I_n, ∏_{k≠n} I_k), columns in C order of the remaining modes."""
    return np.moveaxis(tensor, mode, 0).reshape(tensor.shape[mode], -1)


GRAM_BLOCK_ELEMENTS = 1 << 16
"""Entries of B copied per block by :func:`mode_gram` (512 KiB of float64: the block stays in cache while it is
multiplied, so B is read from memory once per mode)."""


def mode_gram(tensor: np.ndarray, mode: int) -> np.ndarray:
    """The Gram matrix B_(n) B_(n)ᵀ of the n-mode unfolding, shape (I_n, I_n), without forming B_(n).

    B (C-contiguous) is viewed as (A, I_n, C) with A = ∏_{k<n} I_k and C = ∏_{k>n} I_k, so B_(n) B_(n)ᵀ =
    Σ_a B[a] B[a]ᵀ. When C is large each B[a] is already a contiguous (I_n, C) matrix; otherwise blocks of
    consecutive a are laid out as (I_n, block·C) in a small buffer. Either way the products are BLAS rank-k
    updates on data in cache, and the cost is one pass over B instead of the copy that ``unfold`` makes.
    """
    tensor = np.ascontiguousarray(tensor)
    size = tensor.shape[mode]
    before = math.prod(tensor.shape[:mode])
    after = math.prod(tensor.shape[mode + 1 :])
    if after == 1:
        rows = tensor.reshape(before, size)
        return rows.T @ rows
    blocks = tensor.reshape(before, size, after)
    per_block = max(1, GRAM_BLOCK_ELEMENTS // (size * after))
    gram = np.zeros((size, size))
    for start in range(0, before, per_block):
        chunk = blocks[start : start + per_block]
        gram += _row_gram(chunk[0] if chunk.shape[0] == 1 else np.moveaxis(chunk, 1, 0).reshape(size, -1))
    return gram


SMALL_GRAM_ROWS = 5
"""Up to this many rows, :func:`_row_gram` takes the dot products of the rows one by one."""


def _row_gram(wide: np.ndarray) -> np.ndarray:
    """``wide @ wide.T`` of a C-contiguous (n, K) matrix; for n ≤ :data:`SMALL_GRAM_ROWS` from its n(n+1)/2 row dot
    products (numpy's own single-threaded inner loop), which a BLAS matrix product with so few rows is two to four
    times slower than."""
    n = wide.shape[0]
    if n > SMALL_GRAM_ROWS:
        return wide @ wide.T
    gram = np.empty((n, n))
    for i in range(n):
        for j in range(i, n):
            gram[i, j] = gram[j, i] = np.einsum("k,k->", wide[i], wide[j])
    return gram


GRAM_GROUP_ROWS = 32
"""The largest joint size of the leading (or trailing) modes whose Gram matrices :func:`mode_grams` takes from one
Gram matrix of their joint unfolding (a product of that many rows costs about that many passes' arithmetic, but one
pass over B and one BLAS call, which wins for the small modes of a rule base)."""


def mode_grams(tensor: np.ndarray) -> list[np.ndarray]:
    """The Gram matrices B_(n) B_(n)ᵀ of every mode, ``[(I_n, I_n)]``.

    The leading modes 1…m whose sizes multiply to at most :data:`GRAM_GROUP_ROWS` are unfolded together, B as an
    (I_1⋯I_m, rest) matrix W, and each of their Gram matrices is a partial trace of W Wᵀ over the other modes of
    the group; the trailing modes likewise from Wᵀ W; every other mode by :func:`mode_gram`.
    """
    tensor = np.ascontiguousarray(tensor)
    shape = tensor.shape
    order = len(shape)
    lead = _group_length(shape)
    trail = min(_group_length(shape[::-1]), order - lead)
    grams: list[np.ndarray | None] = [None] * order
    if lead >= 2:
        rows = tensor.reshape(math.prod(shape[:lead]), -1)
        grams[:lead] = _partial_traces(_row_gram(rows), shape[:lead])
    if trail >= 2:
        columns = tensor.reshape(-1, math.prod(shape[order - trail :]))
        grams[order - trail :] = _partial_traces(columns.T @ columns, shape[order - trail :])
    return [mode_gram(tensor, mode) if gram is None else gram for mode, gram in enumerate(grams)]


_ROW_SUBSCRIPTS, _COLUMN_SUBSCRIPTS = "abcdefghijklm", "nopqrstuvwxyz"
"""The einsum subscripts of a group's row and column modes: a group has at most 13 modes (sizes 1 multiply to 1)."""


def _group_length(sizes: Sequence[int]) -> int:
    """How many leading ``sizes`` multiply to at most :data:`GRAM_GROUP_ROWS` (at most 13, the subscripts there are)."""
    length, product = 0, 1
    for size in sizes[: len(_ROW_SUBSCRIPTS)]:
        product *= size
        if product > GRAM_GROUP_ROWS:
            break
        length += 1
    return length


def _partial_traces(joint: np.ndarray, sizes: Sequence[int]) -> list[np.ndarray]:
    """From the Gram matrix (∏ sizes, ∏ sizes) of a group of modes, each mode's own Gram matrix: the trace over the
    others (``einsum('abcAbc->aA')`` for the first of three)."""
    m = len(sizes)
    blocks = joint.reshape(*sizes, *sizes)
    rows, columns = _ROW_SUBSCRIPTS[:m], _COLUMN_SUBSCRIPTS[:m]
    return [np.einsum(f"{rows}{rows[:k]}{columns[k]}{rows[k + 1:]}->{rows[k]}{columns[k]}", blocks)
            for k in range(m)]


def mode_product(tensor: np.ndarray, matrix: np.ndarray, mode: int) -> np.ndarray:
    """The n-mode product B ×_n M for M of shape (J, I_n): the result has I_n replaced by J (C-contiguous)."""
    before = math.prod(tensor.shape[:mode])
    after = math.prod(tensor.shape[mode + 1 :])
    size = tensor.shape[mode]
    shape = (*tensor.shape[:mode], matrix.shape[0], *tensor.shape[mode + 1 :])
    tensor = np.ascontiguousarray(tensor)
    if after == 1:
        return (tensor.reshape(before, size) @ matrix.T).reshape(shape)
    if before == 1:
        return (matrix @ tensor.reshape(size, after)).reshape(shape)
    return np.matmul(matrix, tensor.reshape(before, size, after)).reshape(shape)


def multi_mode_product(core: np.ndarray, matrices: Sequence[np.ndarray]) -> np.ndarray:
    """core ×_1 M_1 ×_2 ... ×_N M_N, applying the most shrinking (or least growing) products first."""
    order = sorted(range(len(matrices)), key=lambda n: matrices[n].shape[0] / matrices[n].shape[1])
    result = core
    for mode in order:
        result = mode_product(result, matrices[mode], mode)
    return result


def kron(vectors: Sequence[np.ndarray]) -> np.ndarray:
    """The Kronecker product of small vectors, (∏ len,) (the first index slowest, as in a C-order core); (1,) ones
    for none."""
    if not vectors:
        return np.ones(1)
    product = vectors[0]
    for vector in vectors[1:]:
        product = (product[:, None] * vector).ravel()
    return product


def orthonormalise(core: np.ndarray, bases: Sequence[np.ndarray]) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
    """The same tensor with orthonormal bases: ``U_k = Q_k R_k`` (QR), the core becomes ``core ×_k R_k``.

    Shapes are kept: a basis ``(I_k, r_k)`` must have full column rank ``r_k`` (else `FuzzyQError`).
    """
    check_reduced(core, bases)
    new_core, new_bases = core, []
    for mode, basis in enumerate(bases):
        q, r = np.linalg.qr(basis)
        diag = np.abs(np.diag(r))
        if diag.size and diag.min() <= RANK_TOLERANCE * max(diag.max(), 1.0):
            raise FuzzyQError(f"basis of mode {mode} does not have full column rank; cannot orthonormalise it")
        new_core = mode_product(new_core, r, mode)
        new_bases.append(q)
    return new_core, tuple(new_bases)


def check_reduced(core: np.ndarray, bases: Sequence[np.ndarray]) -> None:
    """FuzzyQError unless ``bases`` are one finite (I_k, r_k) matrix per mode of the finite ``core`` (r_1, …, r_N)."""
    if len(bases) != core.ndim:
        raise FuzzyQError(f"{len(bases)} bases for a core of order {core.ndim}")
    for k, basis in enumerate(bases):
        if basis.ndim != 2 or basis.shape[1] != core.shape[k]:
            raise FuzzyQError(f"basis {k} has shape {basis.shape}; it needs {core.shape[k]} columns")
    if not np.isfinite(core).all() or not all(np.isfinite(basis).all() for basis in bases):
        raise FuzzyQError("the reduced rule base contains NaN or inf")
