"""`fuzzy_q sweep SPEC.yaml [--out DIR] [--address HOST:PORT] [--workers N] [--no-plots] [--json]`: a grid and/or
random sweep of in-process trials on Ray (:mod:`fuzzy_q_ros.experiments.trial` for the specification,
:mod:`fuzzy_q_ros.orchestration.sweep` for the runner).

Writes ``DIR/trials.jsonl`` (every result as it arrives), ``DIR/trials.csv`` (one row per trial: every parameter,
seed, success / collision / timeout, stored parameters, steps, wall time, host) and, with matplotlib installed,
``success_vs_steps.png`` and ``success_vs_parameters.png``. Running it again skips the finished trials. Exit 0 when
every trial finished, 1 when some failed twice (they are listed), 2 for a bad specification.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
from pathlib import Path

import yaml

from fuzzy_q_ros.cli.jsonout import print_json, stdout_to_stderr
from fuzzy_q_ros.errors import FuzzyQError

NAME = "sweep"
HELP = "run a sweep of in-process training trials (grid and random samples, many seeds) on a local Ray or a cluster"
DEFAULT_WORKERS = 2
MAX_SPEC_BYTES = 4 * 2**20
"""Size of a specification file, checked before it is parsed (a specification is a few lines)."""
SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
"""libyaml's safe loader where PyYAML has it (a large list parses in seconds, not minutes), else PyYAML's."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("spec", type=Path, help="sweep specification (YAML: base, grid, samples, seeds)")
    parser.add_argument("--out", type=Path, default=Path("runs/sweep"), help="results directory (default runs/sweep)")
    parser.add_argument("--address", help="join a running Ray cluster at HOST:PORT (default: RAY_ADDRESS, else a "
                                          "local Ray on 127.0.0.1)")
    parser.add_argument("--workers", type=int, default=DEFAULT_WORKERS,
                        help=f"trials at once on a local Ray (default {DEFAULT_WORKERS})")
    parser.add_argument("--no-plots", action="store_true", help="write no PNG plots")
    parser.add_argument("--json", action="store_true", help="print the report as one JSON object on stdout")


def run(args: argparse.Namespace) -> int:
    from fuzzy_q_ros.experiments.trial import expand
    from fuzzy_q_ros.orchestration.sweep import plot, run_sweep

    try:
        size = args.spec.stat().st_size
        if size > MAX_SPEC_BYTES:
            raise FuzzyQError(f"{args.spec} holds {size:,} bytes, more than the {MAX_SPEC_BYTES:,} of a specification")
        spec = yaml.load(args.spec.read_text(), Loader=SAFE_LOADER)
    except OSError as error:
        raise FuzzyQError(f"cannot read {args.spec}: {error.strerror}") from None
    except UnicodeDecodeError as error:
        raise FuzzyQError(f"{args.spec} is not a text file (byte {error.start} is not UTF-8)") from None
    except yaml.YAMLError as error:
        raise FuzzyQError(f"{args.spec} is not YAML: {error}") from None
    trials = expand(spec)
    with stdout_to_stderr() if args.json else contextlib.nullcontext():
        report = run_sweep(trials, args.out, address=args.address, workers=args.workers, progress=not args.json)
        plots = []
        if not args.no_plots and importlib.util.find_spec("matplotlib") is not None and report.done + report.skipped:
            plots = [str(path) for path in plot(args.out)]
    summary = {**report.to_dict(), "results": str(args.out / "trials.csv"), "plots": plots}
    if args.json:
        print_json(summary)
    else:
        print(f"{report.trials} trials: {report.done} run, {report.skipped} already done, {len(report.failed)} "
              f"failed, in {report.seconds:.0f} s on {report.address}; results in {summary['results']}")
        for row in report.failed:
            print(f"failed {row['trial_id']} {row['parameters']}: {row['error']}")
    return 1 if report.failed else 0
