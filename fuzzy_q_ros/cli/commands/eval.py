"""`fuzzy_q eval --checkpoint PATH --episodes N --seed S [--robot R] [--layout L] [--obstacles K]
[--rule-base full|reduced] [--ranks r1,…] [--policy learned|straight] --json`: greedy evaluation on fresh seeded
worlds, in-process.

The robot and its world (:data:`~sim_node.world_config.ROBOT_PRESETS`) are the ones the checkpoint was trained for
(``--robot``, if given, must name it); ``--policy straight`` drives ``--robot`` (default omni). The state design is
the one the checkpoint's partitions describe; ``--design NAME`` (:data:`~fuzzy_q_ros.navigation.designs.DESIGNS`)
only checks that it is that design (the name the checkpoint records, or for a checkpoint that records none, the
partitions), and refuses a mismatch. A reduced or reduced-learning checkpoint is evaluated in its own form, from its
core and bases (``--rule-base`` defaults to the checkpoint's form).

Episode i runs on the world of seed ``S + i`` (default S = 10^6, far from the training seeds, see
:mod:`fuzzy_q_ros.navigation.training`). ``--rule-base reduced`` reduces a full checkpoint by HOSVD to ``--ranks``
(default
``DEFAULT_RANKS``) or uses a reduced checkpoint as it is. ``--policy straight`` heads straight
for the goal (the baseline; no checkpoint needed). Prints one JSON object with ``episodes``, ``success_rate``,
``collision_rate``, ``timeout_rate``, ``mean_steps``, ``mean_return``, ``seeds`` ([first, last]), ``layout``,
``obstacles``, ``policy``, ``robot``, ``design`` (the recorded name, or null), ``rule_base`` and, for a reduced
rule base, ``ranks`` and ``stored_parameters`` / ``stored_full``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from fuzzy_q_ros.cli.commands.compress import parse_ranks
from fuzzy_q_ros.cli.jsonout import print_json, stdout_to_stderr
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.navigation.defaults import (
    DEFAULT_RANKS,
    EVAL_EPISODES,
    EVAL_RULE_BASES,
    EVAL_SEED,
    POLICIES,
)
from fuzzy_q_ros.navigation.designs import DESIGN_NAMES
from fuzzy_q_ros.task import LAYOUTS, OBSTACLE_COUNT, ROBOTS

NAME = "eval"
HELP = "greedy evaluation of a checkpoint (or the straight-line baseline) on fresh seeded worlds"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--checkpoint", type=Path, help="learner checkpoint (not needed with --policy straight)")
    parser.add_argument("--episodes", type=int, default=EVAL_EPISODES,
                        help=f"number of episodes (default {EVAL_EPISODES})")
    parser.add_argument("--seed", type=int, default=EVAL_SEED, help=f"first episode seed (default {EVAL_SEED})")
    parser.add_argument("--robot", choices=ROBOTS,
                        help="the robot and its world (default: the checkpoint's; with --policy straight "
                             f"{ROBOTS[0]})")
    parser.add_argument("--design", choices=DESIGN_NAMES,
                        help="check that the checkpoint was trained with this named state design (its partitions "
                             "give the design; a mismatch is refused)")
    parser.add_argument("--layout", choices=LAYOUTS, default=LAYOUTS[0], help=f"world layout (default {LAYOUTS[0]})")
    parser.add_argument("--obstacles", type=int, default=OBSTACLE_COUNT,
                        help=f"obstacles of the random layout (default {OBSTACLE_COUNT})")
    parser.add_argument("--rule-base", choices=EVAL_RULE_BASES,
                        help="rule base to act on: full, or reduced (a full checkpoint's HOSVD to --ranks); default "
                             "the checkpoint's own form")
    parser.add_argument("--ranks", type=parse_ranks, help="HOSVD ranks for --rule-base reduced of a full checkpoint")
    parser.add_argument("--policy", choices=POLICIES, default=POLICIES[0], help="policy to evaluate")
    parser.add_argument("--json", action="store_true", help="print exactly one JSON object on stdout")


def evaluation(args: argparse.Namespace) -> dict:
    """Load, optionally reduce, and evaluate; return the report (module docstring)."""
    from fuzzy_q_ros.core.fuzzy_q_learning import FuzzyQLearner
    from fuzzy_q_ros.core.rule_base import RuleBase
    from fuzzy_q_ros.navigation.checkpoints import load_learner
    from fuzzy_q_ros.navigation.evaluation import evaluate, robot_settings
    from fuzzy_q_ros.navigation.trained_task import checkpoint_robot, require_robot
    from fuzzy_q_ros.reduction.hosvd import reduce_rule_base

    report: dict = {"policy": args.policy}
    if args.policy == "straight":
        if args.checkpoint is not None or args.rule_base is not None or args.ranks is not None or args.design:
            raise FuzzyQError("--policy straight takes no --checkpoint, --rule-base, --ranks or --design")
        robot = args.robot or ROBOTS[0]
        world, _ = robot_settings(robot)
        return {**report, "robot": robot, **evaluate("straight", args.episodes, args.seed, layout=args.layout,
                                                     obstacles=args.obstacles, world=world).to_dict(outcomes=True)}
    if args.checkpoint is None:
        raise FuzzyQError("--checkpoint is required with --policy learned")
    learner = load_learner(args.checkpoint)
    robot = checkpoint_robot(args.checkpoint)
    if args.robot is not None:
        require_robot(args.checkpoint, args.robot)
    report["robot"] = robot
    report["design"] = checkpoint_design(args.checkpoint, learner.value_function, args.design)
    world, _ = robot_settings(robot)
    vf = learner.value_function
    if args.rule_base is None:
        args.rule_base = "full" if isinstance(vf, RuleBase) else "reduced"
    if args.rule_base == "full" and not isinstance(vf, RuleBase):
        raise FuzzyQError(f"{args.checkpoint} holds a {vf.checkpoint_kind!r} rule base; use --rule-base reduced")
    if args.ranks is not None and (args.rule_base != "reduced" or not isinstance(vf, RuleBase)):
        raise FuzzyQError("--ranks applies only to --rule-base reduced of a full checkpoint")
    report["rule_base"] = args.rule_base
    if args.rule_base == "reduced":
        stored_full = math.prod(vf.q.shape) if isinstance(vf, RuleBase) else math.prod(vf.shape)
        if isinstance(vf, RuleBase):
            vf = reduce_rule_base(vf.q, vf.partitions, vf.action_partition, ranks=args.ranks or DEFAULT_RANKS)
            learner = FuzzyQLearner(vf, learner.config, learner.rng)
        stored = vf.n_parameters if hasattr(vf, "n_parameters") else vf.stored_parameters
        report.update(ranks=list(vf.ranks), stored_parameters=int(stored), stored_full=int(stored_full),
                      compression=stored_full / stored)
    return {**report, **evaluate(learner, args.episodes, args.seed, layout=args.layout, obstacles=args.obstacles,
                                 world=world).to_dict(outcomes=True)}


def checkpoint_design(path: Path, value_function: object, name: str | None) -> str | None:
    """The design name the checkpoint at ``path`` records (None: none); FuzzyQError when ``name`` is given and the
    checkpoint was trained with another design (by its recorded name, or else by its partitions)."""
    from fuzzy_q_ros.core.checkpoint import read_task
    from fuzzy_q_ros.navigation.designs import design_named

    recorded = read_task(path).get("design")
    if name is None or name == recorded:
        return recorded
    if recorded is not None:
        raise FuzzyQError(f"--design {name}: {path} was trained with the {recorded!r} design (a checkpoint carries its "
                          "partitions: leave --design out)")
    if not design_named(name).matches(value_function):
        raise FuzzyQError(f"--design {name}: the partitions of {path} are not those of the {name!r} design")
    return recorded


def run(args: argparse.Namespace) -> int:
    if args.json:
        with stdout_to_stderr():
            report = evaluation(args)
        report.pop("outcomes")
        print_json(report)
        return 0
    report = evaluation(args)
    print(f"{report['episodes']} episodes (seeds {report['seeds'][0]}..{report['seeds'][1]}, {report['robot']}, "
          f"{args.layout}, {args.obstacles} obstacles), {args.policy} policy: success {report['success_rate']:.1%}, "
          f"collision {report['collision_rate']:.1%}, timeout {report['timeout_rate']:.1%}, mean steps "
          f"{report['mean_steps']:.1f}")
    return 0
