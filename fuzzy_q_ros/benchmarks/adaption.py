"""Method 2 (n-mode fast adaption) vs re-running HOSVD (Method 1) on the extended rule base, at the same ranks.

The rule base is a 5^8×3×8 consequent tensor (8 state dimensions of 5 sets, one of 3, 8 actions; 9.4 M consequents)
of multilinear ranks (2, …, 2, 2, 4) plus noise of standard deviation ``NOISE``; its truncated HOSVD at those ranks
is the reduced form. Two new mode-0 slices (refined centres between sets) are the interpolated neighbours plus
noise of the same level, as reinforcement observed there would add. Fast adaption embeds them under the error band
``TOLERANCE``; the reference runs :func:`fuzzy_q_ros.reduction.hosvd.hosvd` on ``E = [B A]_0`` at the same ranks. Both
errors are max |Ê − E| over the whole extended tensor. Timings alternate the two in one run (medians).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fuzzy_q_ros.benchmarks import alternating_ratio
from fuzzy_q_ros.reduction.fast_adaption import ModeAdapter
from fuzzy_q_ros.reduction.hosvd import hosvd
from fuzzy_q_ros.reduction.tensor import mode_product, multi_mode_product

NAME = "adaption"
TARGETS = {"speedup_vs_hosvd": ">= 100"}
NOISE = 1e-3
TOLERANCE = 1e-2


def _problem(shape: tuple[int, ...], ranks: tuple[int, ...], seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The rule base B (shape) and two new mode-0 slices A: interpolations at 1/4 and 5/8 of the first intervals."""
    rng = np.random.default_rng(seed)
    core = rng.normal(size=ranks)
    bases = [np.linalg.qr(rng.normal(size=(size, rank)))[0] for size, rank in zip(shape, ranks, strict=True)]
    B = multi_mode_product(core, bases) + NOISE * rng.normal(size=shape)
    weights = np.zeros((2, shape[0]))
    weights[0, :2] = (0.75, 0.25)
    weights[1, 1:3] = (0.375, 0.625)
    A = mode_product(B, weights, 0) + NOISE * rng.normal(size=(2, *shape[1:]))
    return B, A


def run(quick: bool) -> dict:
    """Time fast adaption and HOSVD side by side; report the speed-up and both errors."""
    states = 6 if quick else 8
    shape = (*([5] * states), 3, 8)
    ranks = (*([2] * states), 2, 4)
    B, A = _problem(shape, ranks, seed=0)
    reduced = hosvd(B, ranks=ranks)
    extended = np.concatenate([B, A], axis=0)

    def adapt():
        return ModeAdapter(reduced.core, reduced.bases, 0).adapt(A, TOLERANCE)

    def reference():
        return hosvd(extended, ranks=ranks)

    timing = alternating_ratio(adapt, reference, rounds=3 if quick else 5)
    adaption = adapt()
    error_adaption = float(np.abs(adaption.to_tensor() - extended).max()) if not adaption.rejected else float("inf")
    error_hosvd = float(np.abs(reference().to_tensor() - extended).max())
    return {
        "metrics": {
            "speedup_vs_hosvd": 1.0 / timing["ratio"],
            "max_error_adaption": error_adaption,
            "max_error_hosvd": error_hosvd,
            "adaption_s": timing["ours_s"],
            "hosvd_s": timing["reference_s"],
            "rejected_slices": len(adaption.rejected),
        },
        "data": {"shape": list(shape), "ranks": list(ranks), "new_slices": int(A.shape[0]), "noise": NOISE,
                 "tolerance": TOLERANCE},
    }


def plot(result: dict, out_dir: Path) -> list[Path]:
    """A bar chart of the two median times (log scale) with their errors."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metrics = result["metrics"]
    figure, axis = plt.subplots(figsize=(5, 3.5))
    labels = ["fast adaption (Method 2)", "HOSVD of [B A] (Method 1)"]
    times = [metrics["adaption_s"], metrics["hosvd_s"]]
    errors = [metrics["max_error_adaption"], metrics["max_error_hosvd"]]
    axis.bar(labels, times, color=["tab:green", "tab:gray"])
    axis.set_yscale("log")
    axis.set_ylabel("median time (s)")
    for x, (seconds, error) in enumerate(zip(times, errors, strict=True)):
        axis.annotate(f"{seconds * 1e3:.1f} ms\nmax err {error:.1e}", (x, seconds), ha="center", va="bottom")
    axis.set_title(f"{'×'.join(map(str, result['data']['shape']))}: {metrics['speedup_vs_hosvd']:.0f}× faster")
    figure.tight_layout()
    path = Path(out_dir) / "adaption.png"
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return [path]
