"""Sketched residuals: the unrepresented updates of learning in the reduced form at O(Σ I_n p) per update.

The exact accumulators of :mod:`fuzzy_q_ros.reduced_learning.residuals` hold ``R_n`` of shape (I_n, ∏_{k≠n} r_k) per
mode: as large as the core, per mode, and their upkeep costs several core-sized products per update. Rank growth only
needs three things of ``R_n``: its norm (when to grow), its dominant left singular vector (which direction to add) and
its row norms (where the refine step inserts a set). A random sketch ``Y_n = R_n Ω_n`` (I_n, p) keeps all three, as in
the streaming Tucker sketches of Sun et al. (2020): ``Ω_n = ⊙_{k≠n} Ω_k`` is the Khatri–Rao product of per-mode
random-sign (Rademacher) test matrices ``Ω_k`` (r_k, p), so an update's share

    ΔY_n = α δ · ρ_n ∘ (∏_{k≠n} Ω_kᵀ m_kʳ)     (ρ_n = m_n − U_n m_nʳ, the product elementwise over the p columns)

costs O(I_n p + Σ_k r_k p), never a core-sized product. Each column ω of Ω_n has E[ω ωᵀ] = I, so
``‖Y_n‖²_F / p`` is an unbiased estimate of ``‖R_n‖²_F`` and ``‖Y_n[i]‖² / p`` of the row norms; the left
singular vectors of Y_n approximate those of R_n (the randomised range finder). Signs rather than Gaussians: a
product of ten Gaussians is heavy-tailed, and with Gaussian tests the norm estimates of a five-mode rule base were
off by up to 140 % at p = 16 and 22 % at p = 512, against 32 % and 7 % with signs (test/unit/test_residual_sketch.py
has the oracle).

Growth of mode n adds the dominant left singular vector w of Y_n (orthogonal to U_n by construction, since every
ρ_n is) and a zero core slice: unlike the exact accumulator, the sketch cannot give back the accumulated update
along w (``wᵀ R_n``), so it is learned again from the next updates. Y_n loses its component along w; Ω_n gets a
new Gaussian row for the new coordinate, and the other sketches stay valid (their accumulators had zeros there).
A refine step interpolates Y_mode like the consequents; the other modes' sketches restart from zero, since the
core coordinates along the refined mode change basis, which a sketch cannot follow.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.reduced_learning.firing import ReducedFiring
from fuzzy_q_ros.reduced_learning.residuals import unit_outside

SIGNS = np.array([-1.0, 1.0])
"""The entries of the test matrices."""


class ResidualSketch:
    """Sketches Y_n (I_n, p) of the unrepresented updates of every mode (module docstring), stored stacked and
    zero-padded as one (N + 1, max I_n, p) array so that an update is a handful of array operations.

    Parameters
    ----------
    shape : (I_1, …, I_N, U), the mode sizes (state modes, then the action mode)
    ranks : (r_1, …, r_N, r_a)
    width : p, columns of every sketch (>= 1)
    seed : seed of the random signs of the test matrices; the row added when mode n reaches rank r is drawn from
        ``(seed, n, r)``, so a resumed run draws the same rows.
    """

    def __init__(self, shape: Sequence[int], ranks: Sequence[int], width: int, seed: int = 0) -> None:
        if isinstance(width, bool) or not isinstance(width, int) or width < 1:
            raise FuzzyQError(f"residual_sketch must be an integer >= 1, got {width!r}")
        self.shape, self.width, self.seed = tuple(int(s) for s in shape), width, int(seed)
        self.tests = [np.vstack([self._row(mode, r) for r in range(rank)]) for mode, rank in enumerate(ranks)]
        self._stack = np.zeros((len(self.shape), max(self.shape), width))
        self._restack()

    @property
    def sketches(self) -> list[np.ndarray]:
        """Y_n per mode, (I_n, p) views of the stacked array."""
        return [self._stack[mode, :size] for mode, size in enumerate(self.shape)]

    def _row(self, mode: int, rank: int) -> np.ndarray:
        """The test-matrix row of mode ``mode``'s coordinate ``rank`` (p,), drawn from ``(seed, mode, rank)``."""
        return np.random.default_rng((self.seed, mode, rank)).choice(SIGNS, self.width)

    def _restack(self) -> None:
        """The tests stacked and zero-padded, (N + 1, max r, p), for the vectorised update."""
        ranks = [test.shape[0] for test in self.tests]
        self._tests = np.zeros((len(ranks), max(ranks), self.width))
        for mode, test in enumerate(self.tests):
            self._tests[mode, : test.shape[0]] = test

    def add(self, vectors: np.ndarray, outside: np.ndarray, scale: float) -> None:
        """Add one update's share: ``vectors`` (N + 1, max r) the reduced memberships and the action row,
        ``outside`` (N + 1, max I) the residual memberships ρ_n, both zero-padded; ``scale`` α δ."""
        projected = np.einsum("kr,krp->kp", vectors, self._tests)
        ones = np.ones((1, self.width))
        before = np.cumprod(np.vstack([ones, projected[:-1]]), axis=0)
        after = np.vstack([np.cumprod(projected[:0:-1], axis=0)[::-1], ones])
        self._stack += (scale * outside)[:, :, None] * (before * after)[:, None, :]

    def norms(self) -> tuple[float, ...]:
        """Estimated ‖R_n‖_F per mode, sqrt(‖Y_n‖²_F / p)."""
        squares = np.einsum("kip,kip->k", self._stack, self._stack) / self.width
        return tuple(math.sqrt(float(square)) for square in squares)

    def profile(self, mode: int) -> np.ndarray:
        """(I_n,) estimated row norms of R_mode."""
        return np.linalg.norm(self.sketches[mode], axis=1) / math.sqrt(self.width)

    def direction(self, mode: int, basis: np.ndarray) -> np.ndarray | None:
        """The unit vector (I_n,) that growth of ``mode`` adds: the dominant left singular vector of Y_mode,
        orthogonalised against ``basis`` (I_n, r_n); None when nothing is left outside its span."""
        left, _, _ = np.linalg.svd(self.sketches[mode], full_matrices=False)
        return unit_outside(left[:, 0], basis)

    def grow(self, mode: int, direction: np.ndarray) -> None:
        """Mode ``mode`` gained the basis column ``direction``: Y_mode loses its component along it and the test
        matrix a new row."""
        sketch = self.sketches[mode]
        sketch -= np.outer(direction, direction @ sketch)
        self.tests[mode] = np.vstack([self.tests[mode], self._row(mode, self.tests[mode].shape[0])])
        self._restack()

    def refined(self, mode: int, interpolated: np.ndarray, basis: np.ndarray) -> None:
        """Mode ``mode`` was refined: its sketch becomes ``interpolated`` (I_new, p) without its part in
        span(``basis``); the other sketches restart (module docstring)."""
        self.shape = tuple(interpolated.shape[0] if k == mode else size for k, size in enumerate(self.shape))
        self._stack = np.zeros((len(self.shape), max(self.shape), self.width))
        self._stack[mode, : interpolated.shape[0]] = interpolated - basis @ (basis.T @ interpolated)

    def arrays(self) -> dict[str, np.ndarray]:
        """``sketch_<k>`` and ``sketch_test_<k>`` per mode, for a checkpoint."""
        arrays = {f"sketch_{k}": y for k, y in enumerate(self.sketches)}
        arrays.update({f"sketch_test_{k}": test for k, test in enumerate(self.tests)})
        return arrays

    def restore(self, arrays: Mapping[str, np.ndarray]) -> None:
        """Take back :meth:`arrays`; FuzzyQError when they do not fit the shapes and ranks."""
        count = len(self.shape)
        sketches = [np.asarray(arrays[f"sketch_{k}"], dtype=float) for k in range(count)]
        tests = [np.asarray(arrays[f"sketch_test_{k}"], dtype=float) for k in range(count)]
        if ([y.shape for y in sketches] != [y.shape for y in self.sketches]
                or [t.shape for t in tests] != [t.shape for t in self.tests]):
            raise FuzzyQError("residual sketches do not match the ranks and partitions")
        for mode, sketch in enumerate(sketches):
            self._stack[mode, : sketch.shape[0]] = sketch
        self.tests = tests
        self._restack()


class SketchedGrowth:
    """Rank growth from the sketches, for a :class:`~fuzzy_q_ros.reduced_learning.learning.ReducedValueFunction`
    built with ``residual_sketch`` > 0 (a base of that class only, beside
    :class:`~fuzzy_q_ros.reduced_learning.residuals.ResidualTracking`)."""

    def _sketch_update(self, firing: ReducedFiring, action: int, scale: float) -> None:
        """Add the update's unrepresented part to the sketches; grow every mode whose estimated ‖R_n‖_F exceeds
        the threshold (:mod:`fuzzy_q_ros.reduced_learning.sketch`)."""
        vectors, bases, rows = self._sketch_layout()
        n_states = len(self.partitions)
        self.reduced_memberships(firing)
        vectors[:n_states, : firing.stacked.shape[1]] = firing.stacked
        vectors[n_states, : self.ranks[-1]] = self.bases[-1][action]
        memberships = np.zeros(bases.shape[:2])
        memberships[rows, firing.lower] = 1.0 - firing.upper_weights
        memberships[rows, firing.lower + 1] += firing.upper_weights
        memberships[n_states, action] = 1.0
        self.sketch.add(vectors, memberships - np.einsum("kir,kr->ki", bases, vectors), scale)
        if self.growth_threshold is None:
            return
        grown = False
        for mode, norm in enumerate(self.sketch.norms()):
            if norm > self.growth_threshold and self._can_grow(mode):
                grown = self._grow_sketched(mode, norm) or grown
        if grown:
            self._reset_buffer()

    def _grow_sketched(self, mode: int, norm: float) -> bool:
        """Add the sketch's dominant unrepresented direction of ``mode`` to U_mode with a zero core slice."""
        direction = self.sketch.direction(mode, self.bases[mode])
        if direction is None:
            return False
        shape = list(self.core.shape)
        shape[mode] = 1
        self._append_direction(mode, direction, np.zeros(shape), norm)
        self.sketch.grow(mode, direction)
        return True

    def _sketch_layout(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Work arrays of a sketch update for the current ranks: the vectors (N + 1, max r), every basis stacked
        and zero-padded (N + 1, max I, max r), and the state-mode row indices (N,)."""
        if self._sketch_version != self.version:
            ranks = self.ranks
            bases = np.zeros((len(ranks), max(self.shape), max(ranks)))
            for mode, basis in enumerate(self.bases):
                bases[mode, : basis.shape[0], : basis.shape[1]] = basis
            self._sketch_arrays = (np.zeros((len(ranks), max(ranks))), bases, np.arange(len(self.partitions)))
            self._sketch_version = self.version
        return self._sketch_arrays
