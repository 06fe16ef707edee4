"""Benchmark harness: python tools/bench.py [NAME ...] [--json]

Each benchmark is a module in tools/benchmarks/ with a ``run() -> dict[str, float]`` function and
a ``DESCRIPTION`` (figure name -> what it means, with its unit). Without names, every benchmark
runs. Every result also carries ``machine_reference_us``, a fixed workload timed just before the
benchmark, because this VM's speed drifts with the host's load. The table goes to stdout; with
--json, one JSON object {name: {figure: value}} and nothing else goes to stdout. Figures are
measured on this machine: record them in BENCHMARKS.md with the machine and the date, and keep
them out of tests.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import platform
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # as the juggle command does (juggle/cli/main.py)
sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchmarks._timing import machine_reference_us  # noqa: E402

AVAILABLE = sorted(
    p.stem for p in (Path(__file__).resolve().parent / "benchmarks").glob("*.py")
    if not p.stem.startswith("_")
)


_REFERENCE_MEANING = ("a fixed CPython + numpy workload [us], measured before the benchmark: "
                      "this VM's speed drifts up to 2x, compare runs by it")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Run the project's benchmarks.")
    parser.add_argument("names", nargs="*", metavar="NAME",
                        help=f"benchmarks to run (default: all of {', '.join(AVAILABLE)})")
    parser.add_argument("--json", action="store_true", help="print one JSON object only")
    args = parser.parse_args(argv)
    unknown = [n for n in args.names if n not in AVAILABLE]
    if unknown:
        parser.error(f"unknown benchmark {unknown[0]!r}; available: {', '.join(AVAILABLE)}")
    results: dict[str, dict[str, float]] = {}
    for name in args.names or AVAILABLE:
        module = importlib.import_module(f"benchmarks.{name}")
        if not args.json:
            print(f"running {name} ...", file=sys.stderr, flush=True)
        start = time.perf_counter()
        reference = machine_reference_us()
        figures = module.run()
        figures["machine_reference_us"] = reference
        results[name] = figures
        if not args.json:
            _print_table(name, figures, module.DESCRIPTION, time.perf_counter() - start)
    if args.json:
        json.dump(results, sys.stdout, indent=2)
        sys.stdout.write("\n")
    return 0


def _print_table(name: str, figures: dict[str, float], description: dict[str, str],
                 seconds: float) -> None:
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    description = {**description, "machine_reference_us": _REFERENCE_MEANING}
    table = Table("figure", "value", "meaning",
                  title=f"{name} ({platform.node()}, {os.cpu_count()} cores, {seconds:.1f} s)")
    for key, value in figures.items():
        table.add_row(key, f"{value:.4g}", escape(description.get(key, "")))
    Console().print(table)


if __name__ == "__main__":
    sys.exit(main())
