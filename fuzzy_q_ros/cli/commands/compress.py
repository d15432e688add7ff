"""`fuzzy_q compress --checkpoint PATH [--ranks r1,r2,…] [--tol T] [--snnn] --out PATH [--json]`: Method 1 on a
trained rule base.

Reads a learner checkpoint holding a full rule base (consequents ``q`` of shape (I_1, …, I_N, U) with its
partitions) or a reduced one (kind ``reduced``, or ``reduced_learning`` as rank-adaptive learning writes it), reduces
it by HOSVD (exact without ``--ranks``/``--tol``; a reduced one from its core and bases,
:func:`~fuzzy_q_ros.reduction.hosvd.reduce_factored`, at most to its stored ranks), optionally applies the SN/NN
transforms
(Remark 1), writes a learner checkpoint of kind ``reduced`` (core, bases, singular values, partitions, ``q`` = the
reduced tensor; the same hyper-parameters, counters, RNG state and task labels (robot and design, checked on read
and against the arrays before they are copied), so ``load_learner`` resumes from it) and reports the ranks, every
mode's singular values, the Remark 2 bound beside the actual largest error over the grid and over random states,
and the stored parameters and multiply-adds per inference, full vs reduced.
The written checkpoint holds the represented tensor ``q``, so a rule base whose full tensor would exceed
:data:`~fuzzy_q_ros.navigation.lifecycle.MAX_FULL_CONSEQUENTS` consequents (the ``dense`` design) is refused, naming
its size.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from fuzzy_q_ros.cli.jsonout import print_json, stdout_to_stderr
from fuzzy_q_ros.errors import FuzzyQError

NAME = "compress"
HELP = "reduce a trained rule base by HOSVD (paper Method 1) and report the error bound and the savings"

RANDOM_STATES = 2000


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--checkpoint", type=Path, required=True,
                        help="checkpoint of a trained rule base (full, reduced or reduced-learning)")
    parser.add_argument("--ranks", type=parse_ranks, help="ranks per mode, state modes then the action mode: r1,r2,…")
    parser.add_argument("--tol", type=float, help="absolute error bound to meet (Q units); chooses the ranks")
    parser.add_argument("--snnn", action="store_true", help="sum-normalised, non-negative bases (Remark 1)")
    parser.add_argument("--normal", action="store_true", help="with --snnn: close-to-normal bases too (NO)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random states the error is measured on")
    parser.add_argument("--out", type=Path, required=True, help="path of the reduced checkpoint to write")
    parser.add_argument("--json", action="store_true", help="print exactly one JSON object on stdout")


def parse_ranks(text: str) -> tuple[int, ...]:
    """``"2,2,3"`` -> (2, 2, 3); argparse turns the ValueError into an exit-2 usage message."""
    try:
        ranks = tuple(int(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"ranks must be comma-separated integers, got {text!r}") from None
    return ranks


def compress(args: argparse.Namespace) -> dict:
    """Reduce, measure and write; return the report (see the module docstring)."""
    from fuzzy_q_ros.core.checkpoint import save_learner
    from fuzzy_q_ros.core.fuzzy_q_learning import FuzzyQLearner
    from fuzzy_q_ros.core.rule_base import RuleBase
    from fuzzy_q_ros.navigation.checkpoints import load_learner
    from fuzzy_q_ros.navigation.lifecycle import refuse_unholdable
    from fuzzy_q_ros.navigation.trained_task import read_labels
    from fuzzy_q_ros.reduction.cost import reduction_cost
    from fuzzy_q_ros.reduction.hosvd import reduce_factored, reduce_rule_base
    from fuzzy_q_ros.reduction.snnn import snnn

    if args.normal and not args.snnn:
        raise FuzzyQError("--normal needs --snnn")
    if args.out.resolve() == args.checkpoint.resolve():
        raise FuzzyQError(f"--out {args.out} would overwrite the input checkpoint")
    learner = load_learner(args.checkpoint)
    rule_base = learner.value_function
    refuse_unholdable(math.prod(rule_base.shape), f"{args.checkpoint}: the reduced checkpoint's q (the represented "
                                                  "tensor)")
    if isinstance(rule_base, RuleBase):
        reduced = reduce_rule_base(rule_base.q, rule_base.partitions, rule_base.action_partition,
                                   ranks=args.ranks, tol=args.tol)
        tensor = rule_base.q
    else:
        reduced = reduce_factored(rule_base.core, rule_base.bases, rule_base.partitions, rule_base.action_partition,
                                  ranks=args.ranks, tol=args.tol)
        tensor = rule_base.to_tensor()
    report: dict = {}
    if args.snnn:
        reduced, checks = snnn(reduced, normal=args.normal)
        report["partition_checks"] = [
            {"row_sum_error": c.row_sum_error, "min_entry": c.min_entry, "normality": c.normality.tolist()}
            for c in checks
        ]
    grid_error = float(np.max(np.abs(tensor - reduced.to_tensor())))
    rng = np.random.default_rng(args.seed)
    low = np.array([p.centres[0] for p in rule_base.partitions])
    high = np.array([p.centres[-1] for p in rule_base.partitions])
    states = rng.uniform(low, high, size=(RANDOM_STATES, low.size))
    full_values = np.array([rule_base.q_values(rule_base.firing(s)) for s in states])
    reduced_values = np.array([reduced.q_values(reduced.firing(s)) for s in states])
    state_error = float(np.max(np.abs(full_values - reduced_values)))
    greedy = float(np.mean(full_values.argmax(axis=1) == reduced_values.argmax(axis=1)))
    cost = reduction_cost(rule_base.shape, reduced.ranks)
    compressed = FuzzyQLearner(reduced, learner.config, learner.rng)
    compressed.episode, compressed.global_step = learner.episode, learner.global_step
    save_learner(args.out, compressed, task=read_labels(args.checkpoint).to_task())
    return {
        "checkpoint": str(args.out),
        "kind": rule_base.checkpoint_kind,
        "shape": list(rule_base.shape),
        "ranks": list(reduced.ranks),
        "singular_values": [values.tolist() for values in reduced.singular_values],
        "error_bound": reduced.error_bound,
        "frobenius_error": reduced.frobenius_error,
        "max_error": max(grid_error, state_error),
        "max_error_grid": grid_error,
        "max_error_states": state_error,
        "greedy_agreement": greedy,
        "stored_full": cost.stored_full,
        "stored_reduced": cost.stored_reduced,
        "madds_full": cost.madds_full,
        "madds_reduced": cost.madds_reduced,
        "snnn": args.snnn,
        **report,
    }


def run(args: argparse.Namespace) -> int:
    with stdout_to_stderr():
        report = compress(args)
    if args.json:
        print_json(report)
    else:
        print(f"ranks {report['ranks']} of {report['shape']}: stored {report['stored_reduced']} of "
              f"{report['stored_full']} parameters, madds {report['madds_reduced']} vs {report['madds_full']}")
        print(f"error bound {report['error_bound']:.4g} >= max error {report['max_error']:.4g} "
              f"(grid {report['max_error_grid']:.4g}, random states {report['max_error_states']:.4g}); "
              f"greedy agreement {report['greedy_agreement']:.3f}")
        print(f"wrote {report['checkpoint']}")
    return 0
