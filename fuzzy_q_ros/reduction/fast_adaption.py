"""n-mode fast adaption of a reduced rule base (paper §3.2, Method 2): embed new slices without any SVD.

A reduced rule base represents the consequent tensor ``B = B^r ×_1 Z_1 ×_2 … ×_N Z_N`` (eq. 8), with the core
``B^r`` of shape ``(r_1, …, r_N)`` and the bases ``Z_k`` of shape ``(J_k, r_k)``. Method 2 extends ``B`` along one
mode ``n`` by a sub-tensor ``A`` of shape ``(J_1, …, I, …, J_N)`` (``I`` new mode-``n`` slices) and represents the
extended rule base ``E = [B A]_n`` with the *same core* and the mode-``n`` basis ``U = [Z_n; V]`` (eq. 9):

    Ê = (B^r ×_{k≠n} Z_k) ×_n U.

Writing ``C = B^r ×_{k≠n} Z_k`` (mode-``n`` size ``r_n``), each new row ``v_i`` of ``V`` is the least-squares fit
``argmin ‖a_i − v_iᵀ C_(n)‖`` of the slice ``a_i`` (row ``i`` of the unfolding ``A_(n)``):

    V = A_(n) C_(n)ᵀ (C_(n) C_(n)ᵀ)⁻¹,   C_(n) C_(n)ᵀ = B^r_(n) (⊗_{k≠n} Z_kᵀZ_k) B^r_(n)ᵀ   (r_n × r_n),
    A_(n) C_(n)ᵀ = (A ×_{k≠n} Z_kᵀ)_(n) B^r_(n)ᵀ.

Both products live in the core's size: nothing of the size of ``B`` is formed except the reconstruction of the new
slices that the error check needs, and the only factorisation is the Cholesky of the ``r_n × r_n`` Gram matrix
(computed once per mode; with orthonormal ``Z_k`` it is ``B^r_(n) B^r_(n)ᵀ``, diagonal for an HOSVD core). No SVD.

The localised error threshold ``∇`` is an element-wise band ``[T_min, T_max]`` on the error ``Ê − A`` of the new
slices (a scalar tolerance ``t`` is the band ``[−t, t]``). A slice whose fit leaves the band is *rejected*: it is not
embedded (the paper's ``I' ≤ I`` selected slices) and is reported with its index and errors. Beyond the paper, the
caller may let the rank of mode ``n`` grow: the worst rejected slice's residual, projected onto the span of the
other modes' bases, becomes a new mode-``n`` slice of the core (an incremental, SVD-free rank-one update), the
rejected slices are refitted against the extended core, and this repeats once per rejected direction. The rows
already in ``U`` get a zero coefficient on a new direction, so the slices already represented do not change.

Orthonormality: ``U = [Z_n; V]`` has ``UᵀU = Z_nᵀZ_n + VᵀV``, no longer the identity, and a grown column is not
normalised either. Inference is unaffected: ``m_nʳ = Uᵀ m_n`` (eq. 8) holds for any basis, so the reduced rule base
is used as is. Adaption along another mode later is unaffected too (the Gram matrices above take any basis).
What needs orthonormal bases (the error identity ``‖B‖² = ‖B^r‖²``, the projected TD update of the reduced
learner) calls :func:`~fuzzy_q_ros.reduction.tensor.orthonormalise`, a QR of each basis absorbed into the core:
same tensor, still no SVD.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.reduction.tensor import RANK_TOLERANCE, check_reduced, mode_product, multi_mode_product, unfold


@dataclass(frozen=True)
class ErrorBand:
    """The localised error threshold ∇ = [T_min, T_max] of Method 2, on the error ``Ê − A`` of the new slices.

    ``lower`` and ``upper`` broadcast to the shape of ``A`` (a scalar, or per element); ±inf leaves a side open.
    """

    lower: np.ndarray
    upper: np.ndarray

    @classmethod
    def of(cls, threshold: float | tuple[object, object] | ErrorBand) -> ErrorBand:
        """A band from a scalar tolerance ``t`` (the band ``[−t, t]``), a ``(T_min, T_max)`` pair or a band."""
        if isinstance(threshold, ErrorBand):
            return threshold
        if isinstance(threshold, tuple):
            if len(threshold) != 2:
                raise FuzzyQError(f"an error band is a (T_min, T_max) pair, got {len(threshold)} items")
            lower, upper = (np.asarray(bound, dtype=float) for bound in threshold)
        else:
            tolerance = float(threshold)
            if not tolerance >= 0.0:
                raise FuzzyQError(f"the error tolerance must be >= 0, got {tolerance}")
            lower, upper = np.asarray(-tolerance), np.asarray(tolerance)
        if np.isnan(lower).any() or np.isnan(upper).any():
            raise FuzzyQError("the error band contains NaN")
        if (lower > upper).any():
            raise FuzzyQError("the error band has T_min > T_max somewhere")
        return cls(lower, upper)

    def violation(self, error: np.ndarray, mode: int,
                  extremes: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """Per mode-``mode`` slice of ``error``: the largest distance outside the band (0 when inside).

        A scalar band needs only each slice's extreme errors (two reductions, no temporary of ``error``'s size;
        ``extremes`` passes them when the caller already has them).
        """
        if self.lower.ndim == 0 and self.upper.ndim == 0:
            low, high = _slice_extremes(error, mode) if extremes is None else extremes
            return np.maximum(np.maximum(self.lower - low, high - self.upper), 0.0)
        try:
            lower = np.broadcast_to(self.lower, error.shape)
            upper = np.broadcast_to(self.upper, error.shape)
        except ValueError as exc:
            raise FuzzyQError(f"the error band {self.lower.shape} does not broadcast to A's shape {error.shape}") \
                from exc
        outside = np.maximum(lower - error, error - upper).clip(min=0.0)
        return outside.max(axis=_other_axes(error.ndim, mode))


@dataclass(frozen=True)
class RejectedSlice:
    """A slice of ``A`` that could not be represented within ∇: its index in ``A`` along mode n and its errors."""

    index: int
    max_error: float
    """max |Ê − A| over the slice, for the best fit the final bases allow."""
    violation: float
    """the largest distance of ``Ê − A`` outside the band."""


@dataclass(frozen=True)
class Adaption:
    """Result of Method 2 along ``mode``: the reduced form of ``E = [B A']_n`` (``A'`` the embedded slices).

    ``bases[mode]`` is ``U = [Z_n; V]`` of shape ``(J_n + I', r_n + grown)``: rows ``J_n + j`` represent slice
    ``embedded[j]`` of ``A``, in increasing order of index. Other bases are the input ones. Not orthonormal in
    mode ``mode`` (see the module docstring).
    """

    core: np.ndarray
    bases: tuple[np.ndarray, ...]
    mode: int
    embedded: np.ndarray
    """indices (along mode n) of the slices of ``A`` that were embedded, increasing, int."""
    rejected: tuple[RejectedSlice, ...]
    slice_errors: np.ndarray
    """(I,) max |Ê − A| of every slice of ``A`` under the final fit (embedded or not)."""
    grown: int
    """how much the rank of mode n grew (0 unless ``grow_rank`` was allowed)."""

    def to_tensor(self) -> np.ndarray:
        """The extended consequent tensor ``Ê`` of shape ``(J_1, …, J_n + I', …, J_N)``."""
        return multi_mode_product(self.core, self.bases)


@dataclass
class _Fit:
    """The current fit of the slices of A during Method 2: core, rows V (I, r), error Ê − A, band violation (I,)."""

    core: np.ndarray
    rows: np.ndarray
    error: np.ndarray
    violation: np.ndarray


class ModeAdapter:
    """Method 2 along one mode of a fixed reduced form, with the ``r_n × r_n`` Gram factor computed once.

    ``core`` (r_1, …, r_N), ``bases[k]`` (J_k, r_k) of full column rank. Reusable for many sub-tensors ``A``.
    """

    def __init__(self, core: np.ndarray, bases: Sequence[np.ndarray], mode: int) -> None:
        check_reduced(core, bases)
        if not 0 <= mode < core.ndim:
            raise FuzzyQError(f"mode {mode} out of range for a rule base of order {core.ndim}")
        self.core = core
        self.bases = tuple(bases)
        self.mode = mode
        self._grams = [basis.T @ basis for basis in self.bases]
        self._factor = _gram_factor(core, self._grams, mode)

    def project(self, A: np.ndarray) -> np.ndarray:
        """``A ×_{k≠n} Z_kᵀ``: shape of the core except mode n, which keeps ``A``'s size ``I``."""
        projected = A
        others = sorted((k for k in range(len(self.bases)) if k != self.mode),
                        key=lambda k: self.bases[k].shape[1] / self.bases[k].shape[0])
        for k in others:
            projected = mode_product(projected, self.bases[k].T, k)
        return projected

    def rows(self, A: np.ndarray) -> np.ndarray:
        """The least-squares rows ``V`` (I, r_n) with ``(B^r ×_{k≠n} Z_k) ×_n V ≈ A``."""
        return self._rows_from_projection(self.project(self._check_slices(A)))

    def adapt(
        self,
        A: np.ndarray,
        threshold: float | tuple[object, object] | ErrorBand,
        *,
        grow_rank: bool = False,
        max_growth: int | None = None,
    ) -> Adaption:
        """Embed the slices of ``A`` that meet ∇ (Method 2); with ``grow_rank``, grow mode n for the others.

        ``A`` (J_1, …, I, …, J_N); ``threshold`` a scalar tolerance, a ``(T_min, T_max)`` pair broadcasting to
        ``A``'s shape, or an `ErrorBand`. ``max_growth`` caps the rank increase (default: up to ``I`` new
        directions). Rejected slices are listed in ``Adaption.rejected``, never silently embedded.
        """
        A = self._check_slices(A, finite=False)
        band = ErrorBand.of(threshold)
        if max_growth is not None and max_growth < 0:
            raise FuzzyQError(f"max_growth must be >= 0, got {max_growth}")
        projected = self.project(A)
        if not np.isfinite(projected).all():
            raise FuzzyQError("A contains NaN or inf (or values so large that its projection overflows)")
        rows = self._rows_from_projection(projected)
        error = self._slices(self.core, rows)
        error -= A
        low, high = _slice_extremes(error, self.mode)
        if not (np.isfinite(low).all() and np.isfinite(high).all()):
            raise FuzzyQError("A contains NaN or inf (or values so large that the fit's error overflows)")
        fit = _Fit(self.core, rows, error, band.violation(error, self.mode, extremes=(low, high)))
        budget = A.shape[self.mode] if max_growth is None else max_growth
        grown = self._grow(A, projected, band, fit, budget) if grow_rank else 0
        accepted = np.flatnonzero(fit.violation == 0.0)
        if grown:
            low, high = _slice_extremes(fit.error, self.mode)
        slice_errors = np.maximum(high, -low)
        rejected = tuple(
            RejectedSlice(int(i), float(slice_errors[i]), float(fit.violation[i]))
            for i in np.flatnonzero(fit.violation > 0.0)
        )
        basis = np.vstack([_pad_columns(self.bases[self.mode], grown), fit.rows[accepted]])
        bases = (*self.bases[: self.mode], basis, *self.bases[self.mode + 1 :])
        return Adaption(fit.core, bases, self.mode, accepted, rejected, slice_errors, grown)

    def _check_slices(self, A: np.ndarray, finite: bool = True) -> np.ndarray:
        """``A`` as floats, checked against the rule base's shape (and finite, unless the caller checks that from
        the fit's error, which already reads every entry)."""
        A = np.asarray(A, dtype=float)
        expected = [basis.shape[0] for basis in self.bases]
        if A.ndim != len(expected) or any(
            size != want for k, (size, want) in enumerate(zip(A.shape, expected, strict=True)) if k != self.mode
        ):
            expected[self.mode] = -1
            raise FuzzyQError(f"A has shape {A.shape}; it must match the rule base {tuple(expected)} except in mode "
                              f"{self.mode}")
        if finite and not np.isfinite(A).all():
            raise FuzzyQError("A contains NaN or inf")
        return A

    def _rows_from_projection(self, projected: np.ndarray, core: np.ndarray | None = None,
                              factor: tuple[np.ndarray, bool] | None = None) -> np.ndarray:
        core = self.core if core is None else core
        factor = self._factor if factor is None else factor
        right = unfold(projected, self.mode) @ unfold(core, self.mode).T
        return scipy.linalg.cho_solve(factor, right.T).T

    def _slices(self, core: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """The represented slices ``(core ×_n rows) ×_{k≠n} Z_k``."""
        return multi_mode_product(core, [rows if k == self.mode else basis for k, basis in enumerate(self.bases)])

    def _grow(self, A: np.ndarray, projected: np.ndarray, band: ErrorBand, fit: _Fit, budget: int) -> int:
        """Grow mode n once per rejected direction (worst slice first) while growth helps and budget remains.

        Updates ``fit`` in place and returns the number of new directions. Only rejected slices are refitted
        after a growth; accepted ones keep their rows (coefficient 0 on the new direction). A growth that brings
        no rejected slice into the band is not kept (its slice stays rejected: its error lies outside the span of
        the other modes' bases, which growing mode n cannot reach).
        """
        n, grown, hopeless = self.mode, 0, set()
        while grown < budget:
            candidates = [i for i in np.flatnonzero(fit.violation > 0.0) if i not in hopeless]
            if not candidates:
                break
            worst = max(candidates, key=lambda i: fit.violation[i])
            direction = self._residual_direction(fit.core, projected, fit.rows, worst)
            if direction is None:
                hopeless.add(worst)
                continue
            core = np.concatenate([fit.core, direction], axis=n)
            factor = _gram_factor(core, self._grams, n)
            refit = np.flatnonzero(fit.violation > 0.0)
            refit_rows = self._rows_from_projection(np.take(projected, refit, axis=n), core, factor)
            refit_error = self._slices(core, refit_rows) - np.take(A, refit, axis=n)
            refit_violation = self._band_violation_at(band, refit_error, refit, A.shape)
            if not (refit_violation == 0.0).any():
                hopeless.add(worst)
                continue
            fit.core = core
            fit.rows = _pad_columns(fit.rows, 1)
            fit.rows[refit] = refit_rows
            index = [slice(None)] * A.ndim
            index[n] = refit
            fit.error[tuple(index)] = refit_error
            fit.violation[refit] = refit_violation
            grown += 1
        return grown

    def _band_violation_at(self, band, error, indices, shape):
        """Band violation of the slices ``indices`` of ``A`` (the band broadcast to ``A``'s full shape)."""
        n = self.mode
        lower = np.take(np.broadcast_to(band.lower, shape), indices, axis=n)
        upper = np.take(np.broadcast_to(band.upper, shape), indices, axis=n)
        return ErrorBand(lower, upper).violation(error, n)

    def _residual_direction(self, core, projected, rows, index):
        """The W-normalised in-span residual of slice ``index`` as a new mode-n core slice, or None if ~0."""
        n = self.mode
        target = _solve_other_modes(np.take(projected, [index], axis=n), self._grams, n)
        residual = target - mode_product(core, rows[[index]], n)
        weighted = residual
        for k, gram in enumerate(self._grams):
            if k != n:
                weighted = mode_product(weighted, gram, k)
        norm = float(np.sqrt(max(np.vdot(residual, weighted), 0.0)))
        scale = max(float(np.sqrt(np.vdot(target, target))), 1.0)
        if norm <= 1e-12 * scale:
            return None
        return residual / norm


def fast_adapt(
    core: np.ndarray,
    bases: Sequence[np.ndarray],
    mode: int,
    A: np.ndarray,
    threshold: float | tuple[object, object] | ErrorBand,
    *,
    grow_rank: bool = False,
    max_growth: int | None = None,
) -> Adaption:
    """Method 2 in one call: ``ModeAdapter(core, bases, mode).adapt(A, threshold, ...)``."""
    return ModeAdapter(core, bases, mode).adapt(A, threshold, grow_rank=grow_rank, max_growth=max_growth)


def _gram_factor(core: np.ndarray, grams: Sequence[np.ndarray], mode: int) -> tuple[np.ndarray, bool]:
    """Cholesky factor of ``C_(n) C_(n)ᵀ = B^r_(n) (⊗_{k≠n} Z_kᵀZ_k) B^r_(n)ᵀ`` (r_n × r_n)."""
    weighted = core
    for k, gram in enumerate(grams):
        if k != mode:
            weighted = mode_product(weighted, gram, k)
    gram_n = unfold(core, mode) @ unfold(weighted, mode).T
    scale = max(float(np.max(np.diag(gram_n), initial=0.0)), np.finfo(float).tiny)
    try:
        factor = scipy.linalg.cho_factor(gram_n, lower=True)
    except np.linalg.LinAlgError:
        factor = None
    if factor is None or np.min(np.diag(factor[0]), initial=np.inf) ** 2 <= RANK_TOLERANCE * scale:
        raise FuzzyQError(f"the core is rank deficient in mode {mode}: remove its zero singular values (exact "
                          f"HOSVD reduction) before adapting that mode")
    return factor


def _solve_other_modes(tensor: np.ndarray, grams: Sequence[np.ndarray], mode: int) -> np.ndarray:
    """``tensor ×_{k≠n} (Z_kᵀZ_k)⁻¹``: coordinates in the other bases from projections onto them."""
    for k, gram in enumerate(grams):
        if k != mode:
            tensor = mode_product(tensor, scipy.linalg.solve(gram, np.eye(gram.shape[0]), assume_a="pos"), k)
    return tensor


def _other_axes(order: int, mode: int) -> tuple[int, ...]:
    return tuple(k for k in range(order) if k != mode)


def _slice_extremes(error: np.ndarray, mode: int) -> tuple[np.ndarray, np.ndarray]:
    """Per mode-``mode`` slice the smallest and the largest entry of ``error``, shapes (I,)."""
    axes = _other_axes(error.ndim, mode)
    return error.min(axis=axes), error.max(axis=axes)


def _pad_columns(matrix: np.ndarray, extra: int) -> np.ndarray:
    return np.hstack([matrix, np.zeros((matrix.shape[0], extra))])
