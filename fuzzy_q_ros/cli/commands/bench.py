"""`fuzzy_q bench NAME|all [--quick] [--json] [--out DIR] [--design NAME]`: run benchmarks, print JSON or a table,
write results."""

from __future__ import annotations

import argparse
import contextlib
import json
import tempfile
from pathlib import Path

from fuzzy_q_ros.cli.jsonout import print_json, stdout_to_stderr
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.navigation.designs import DESIGN_NAMES

NAME = "bench"
HELP = "run a benchmark (or all) and report its metrics against their targets"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("name", help="benchmark name, or `all`")
    parser.add_argument("--quick", action="store_true", help="a smaller version that finishes in under a minute")
    parser.add_argument("--json", action="store_true", help="print exactly one JSON object on stdout")
    parser.add_argument("--out", type=Path, help="directory for NAME.json and the PNG plots")
    parser.add_argument("--checkpoint", type=Path,
                        help="the checkpoint a benchmark that drives one uses (deploy) instead of training one")
    parser.add_argument("--design", choices=DESIGN_NAMES,
                        help="the state design of a benchmark that learns one (learning: only that design's "
                             "compressed-learning runs, beside the default full learner; default: every design)")


def run_one(module, quick: bool, checkpoint: Path | None = None, design: str | None = None,
            out: Path | None = None) -> dict:
    """Run one benchmark module and shape its result as the benchmark contract: ``name``, ``metrics``,
    ``targets``, ``machine`` (docs/cli.md). ``checkpoint`` goes to a module that takes one (``TAKES_CHECKPOINT``),
    ``design`` to one that learns a design (``TAKES_DESIGN``), and a module that leaves trained checkpoints
    (``WRITES_CHECKPOINTS``) writes them under ``out``, or a temporary directory removed afterwards."""
    from fuzzy_q_ros.benchmarks import machine

    options: dict[str, object] = {}
    if getattr(module, "TAKES_CHECKPOINT", False):
        options["checkpoint"] = checkpoint
    if getattr(module, "TAKES_DESIGN", False):
        options["design"] = design
    with contextlib.ExitStack() as stack:
        if getattr(module, "WRITES_CHECKPOINTS", False):
            options["out"] = out if out is not None else Path(
                stack.enter_context(tempfile.TemporaryDirectory(prefix="fuzzy_q_bench_")))
        result = module.run(quick, **options)
    return {
        "name": module.NAME,
        "metrics": result["metrics"],
        "targets": dict(module.TARGETS),
        "machine": machine(),
        "quick": quick,
        "data": result.get("data", {}),
    }


def write(result: dict, module, out: Path) -> list[Path]:
    """Write ``NAME.json`` and the module's plots under ``out``; return the paths written."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{result['name']}.json"
    path.write_text(json.dumps(result, indent=2, allow_nan=False) + "\n")
    plots = module.plot(result, out) if hasattr(module, "plot") else []
    return [path, *plots]


def table(results: list[dict]) -> str:
    """A plain-text table of benchmark, metric, value and target."""
    rows = [("benchmark", "metric", "value", "target")]
    for result in results:
        for metric, value in result["metrics"].items():
            rows.append((result["name"], metric, f"{value:.4g}", result["targets"].get(metric, "")))
    widths = [max(len(row[i]) for row in rows) for i in range(4)]
    return "\n".join("  ".join(cell.ljust(width) for cell, width in zip(row, widths, strict=True)) for row in rows)


def run(args: argparse.Namespace) -> int:
    from fuzzy_q_ros.benchmarks import benchmark_modules

    modules = benchmark_modules()
    if args.name == "all":
        selected = list(modules.values())
    elif args.name in modules:
        selected = [modules[args.name]]
    else:
        raise FuzzyQError(f"unknown benchmark {args.name!r}; known: {', '.join(modules) or 'none yet'}, all")
    if args.checkpoint is not None:
        if not any(getattr(module, "TAKES_CHECKPOINT", False) for module in selected):
            raise FuzzyQError(f"--checkpoint: benchmark {args.name} drives no checkpoint")
        if not args.checkpoint.is_file():
            raise FuzzyQError(f"--checkpoint: no checkpoint at {args.checkpoint}")
        args.checkpoint = args.checkpoint.resolve()
    if args.design is not None and not any(getattr(module, "TAKES_DESIGN", False) for module in selected):
        raise FuzzyQError(f"--design: benchmark {args.name} learns no design")
    results = []
    with stdout_to_stderr():
        for module in selected:
            result = run_one(module, args.quick, args.checkpoint, args.design, args.out)
            results.append(result)
            if args.out is not None:
                write(result, module, args.out)
    if args.json:
        print_json(results[0] if len(results) == 1 else {"results": results})
    else:
        print(table(results))
    return 0
