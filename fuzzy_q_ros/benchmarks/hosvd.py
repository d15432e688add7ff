"""`fuzzy_q bench hosvd`: Method 1 vs TensorLy's HOSVD (``tucker(n_iter_max=0)``), and a rank sweep of a rule base.

Timing: our :func:`~fuzzy_q_ros.reduction.hosvd.hosvd` and TensorLy's on the same random consequent tensors (3^9×8 and
5^8×3×8), truncated to rank 2 per state mode (action mode kept), alternated in one run; the metric is the largest
of the per-tensor median ratios (ours / TensorLy). Accuracy: the relative reconstruction errors of both at the same
ranks, their largest difference.

Sweep: a smooth synthetic rule base (9 state dimensions × 3 sets × 8 headings, value of heading toward the goal
with distance terms, plus noise) reduced to rank r per state mode: stored parameters, the Remark 2 bound, the
largest error over the grid and over random states, and how often the greedy action of the reduced rule base
agrees with the full one's over random states.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fuzzy_q_ros.reduction.cost import reduction_cost
from fuzzy_q_ros.reduction.hosvd import hosvd

NAME = "hosvd"
TARGETS = {"time_ratio_vs_tensorly": "<= 0.1", "max_error_diff_vs_tensorly": "<= 1e-8"}


def synthetic_rule_base(rng: np.random.Generator, sizes: tuple[int, ...], actions: int) -> np.ndarray:
    """Smooth consequents (I_1, …, I_N, U) over states in [0, 1]^N, plus noise.

    Dimension 0 is the goal bearing (−2π/3 … 2π/3), dimensions 1 and 2 the clearance on the left and right: the
    value of heading h is cos(h − bearing) scaled by the mean clearance, minus a penalty for heading toward a
    near side; so the greedy heading varies over the state space.
    """
    grids = np.meshgrid(*[np.linspace(0.0, 1.0, s) for s in sizes], indexing="ij")
    headings = np.linspace(-np.pi, np.pi, actions, endpoint=False)
    bearing = 4.0 * np.pi / 3.0 * (grids[0] - 0.5)
    clearance = sum(grids[1:]) / max(len(grids) - 1, 1)
    q = np.stack([np.cos(h - bearing) * (0.5 + clearance)
                  - 0.6 * (1.0 - grids[1]) * np.maximum(np.sin(h), 0.0)
                  - 0.6 * (1.0 - grids[2]) * np.maximum(-np.sin(h), 0.0) for h in headings], axis=-1)
    return q + 0.02 * rng.standard_normal(q.shape)


def tensorly_hosvd(tensor: np.ndarray, ranks: tuple[int, ...]) -> tuple[np.ndarray, list[np.ndarray]]:
    """TensorLy's HOSVD: Tucker with SVD initialisation and no HOOI iteration."""
    from tensorly.decomposition import tucker

    core, factors = tucker(tensor, rank=list(ranks), n_iter_max=0)
    return core, factors


def relative_error(tensor: np.ndarray, core: np.ndarray) -> float:
    """‖B − B̂‖_F / ‖B‖_F for orthonormal factors, from ‖B‖² − ‖core‖² (the same formula for both)."""
    norm2 = float(np.sum(tensor**2))
    return float(np.sqrt(max(norm2 - float(np.sum(core**2)), 0.0) / norm2))


def sparse_states(sizes: tuple[int, ...], states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two-per-dimension memberships of states (B, N) in uniform partitions of [0, 1]: (B, N, 2) indices, weights."""
    count = np.asarray(sizes)[None, :] - 1
    scaled = states * count
    lower = np.minimum(np.floor(scaled).astype(np.int64), count - 1)
    upper = scaled - lower
    return np.stack([lower, lower + 1], axis=-1), np.stack([1.0 - upper, upper], axis=-1)


def timing(quick: bool) -> dict:
    """Ours vs TensorLy on the two consequent tensors (quick: the 3^9×8 one and a 4^8×3×8 one, fewer rounds)."""
    from fuzzy_q_ros.benchmarks import alternating_ratio

    rng = np.random.default_rng(0)
    shapes = [(3,) * 9 + (8,), ((4,) * 8 if quick else (5,) * 8) + (3, 8)]
    results = {}
    for shape in shapes:
        tensor = rng.standard_normal(shape)
        ranks = (2,) * (len(shape) - 1) + (shape[-1],)
        timed = alternating_ratio(lambda t=tensor, r=ranks: hosvd(t, ranks=r),
                                  lambda t=tensor, r=ranks: tensorly_hosvd(t, r), rounds=3 if quick else 7)
        ours = hosvd(tensor, ranks=ranks)
        reference_core, _ = tensorly_hosvd(tensor, ranks)
        label = "x".join(str(s) for s in shape)
        results[label] = {
            **timed,
            "error_ours": relative_error(tensor, ours.core),
            "error_tensorly": relative_error(tensor, np.asarray(reference_core)),
            "bound_relative": ours.error_bound / ours.norm,
        }
    return results


def sweep(quick: bool) -> dict:
    """Stored parameters, bound, max errors and greedy agreement of the synthetic rule base vs the rank r."""
    rng = np.random.default_rng(1)
    sizes = (3,) * (6 if quick else 9)
    q = synthetic_rule_base(rng, sizes, 8)
    states = rng.uniform(0.0, 1.0, size=(2000, len(sizes)))
    indices, weights = sparse_states(sizes, states)
    exact = hosvd(q)
    full_values = exact.q_values_sparse(indices, weights)
    rows = []
    uniform = [{"ranks": (rank,) * len(sizes) + (action_rank,)} for rank in (1, 2, 3) for action_rank in (2, 4, 8)]
    tolerances = [{"tol": fraction * exact.norm} for fraction in (0.02, 0.05, 0.1, 0.2)]
    for choice in uniform + tolerances:
        reduced = hosvd(q, **choice)
        ranks = reduced.ranks
        values = reduced.q_values_sparse(indices, weights)
        cost = reduction_cost(q.shape, ranks)
        rows.append({
            "ranks": list(ranks),
            "tol": choice.get("tol"),
            "stored_full": cost.stored_full,
            "stored_reduced": cost.stored_reduced,
            "madds_full": cost.madds_full,
            "madds_reduced": cost.madds_reduced,
            "error_bound": reduced.error_bound,
            "max_error_grid": float(np.max(np.abs(q - reduced.to_tensor()))),
            "max_error_states": float(np.max(np.abs(values - full_values))),
            "greedy_agreement": float(np.mean(values.argmax(axis=1) == full_values.argmax(axis=1))),
        })
    return {"shape": list(q.shape), "rows": rows, "singular_values": [v.tolist() for v in exact.singular_values]}


def run(quick: bool) -> dict:
    times = timing(quick)
    swept = sweep(quick)
    metrics = {
        "time_ratio_vs_tensorly": max(t["ratio"] for t in times.values()),
        "max_error_diff_vs_tensorly": max(abs(t["error_ours"] - t["error_tensorly"]) for t in times.values()),
    }
    for label, t in times.items():
        metrics[f"time_ratio_{label}"] = t["ratio"]
        metrics[f"ours_s_{label}"] = t["ours_s"]
        metrics[f"tensorly_s_{label}"] = t["reference_s"]
    rank2 = next(row for row in swept["rows"] if row["ranks"][0] == 2 and row["ranks"][-1] == 8)
    metrics["rank2_greedy_agreement"] = rank2["greedy_agreement"]
    metrics["rank2_storage_ratio"] = rank2["stored_full"] / rank2["stored_reduced"]
    metrics["bound_violations"] = sum(row["max_error_states"] > row["error_bound"] for row in swept["rows"])
    return {"metrics": metrics, "data": {"timing": times, "sweep": swept}}


def plot(result: dict, out_dir: Path) -> list[Path]:
    """Singular values per mode of the synthetic rule base; stored parameters vs max error and greedy agreement."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    swept = result["data"]["sweep"]
    figure, (left, right) = plt.subplots(1, 2, figsize=(12, 4.5))
    for mode, values in enumerate(swept["singular_values"]):
        left.semilogy(np.arange(1, len(values) + 1), np.maximum(values, 1e-17), marker="o",
                      label="action" if mode == len(swept["singular_values"]) - 1 else f"state {mode}")
    left.set(xlabel="index i", ylabel="σ_{n,i}", title=f"n-mode singular values, rule base {swept['shape']}")
    left.legend(fontsize=7, ncol=2)
    rows = swept["rows"]
    stored = [row["stored_reduced"] for row in rows]
    right.loglog(stored, [row["max_error_states"] for row in rows], "o", label="max error, random states")
    right.loglog(stored, [row["error_bound"] for row in rows], "x", label="Remark 2 bound")
    right.set(xlabel="stored parameters", ylabel="error (Q units)", title="rank sweep (labels: greedy agreement)")
    for row, x in zip(rows, stored, strict=True):
        right.annotate(f"{row['greedy_agreement']:.2f}", (x, row["max_error_states"]), fontsize=7)
    right.axvline(rows[0]["stored_full"], color="grey", linestyle=":", label="full rule base")
    right.legend(fontsize=7)
    figure.tight_layout()
    path = out_dir / "hosvd.png"
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return [path]
