"""``dreps-gym bench CONFIG``: run a benchmark config and print its ERT tables."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from trainers.experiments.bench.config import load_bench_config, quick_config
from trainers.experiments.bench.running import run_benchmark


def add_arguments(parser: Any) -> None:
    """Arguments of ``dreps-gym bench CONFIG``."""
    parser.add_argument("config", type=Path, help="benchmark YAML, e.g. configs/bench_paper.yaml")
    parser.add_argument("--out", type=Path, help="output folder (default: runs/bench/<config name>)")
    parser.add_argument(
        "--jobs",
        type=int,
        default=2,
        help="parallel processes (default: 2; 1 runs in this process: on a busy machine export "
        "OPENBLAS_NUM_THREADS=1 first, a multi-threaded BLAS makes the tiny solves far slower)",
    )
    parser.add_argument("--backend", choices=("loky", "ray"), default="loky", help="loky (default) or ray")
    parser.add_argument("--seeds", type=int, help="seeds 0..N-1 (default: the config's)")
    parser.add_argument("--resume", action="store_true", help="keep the runs in OUT/runs.jsonl, run the rest")
    parser.add_argument("--no-tensorboard", action="store_true", help="skip the per-run TensorBoard logs")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="a smoke test: one seed, one problem per group (BBOB: one function per group, its smallest "
        "D, instance 1), a few updates per run",
    )


def run(args: Any) -> int:
    """``dreps-gym bench``: run the config and print ert.md."""
    config = load_bench_config(args.config)
    if args.quick:
        config = quick_config(config)
    if args.jobs < 1:
        raise ValueError(f"--jobs must be >= 1, got {args.jobs}")
    if args.seeds is not None:
        if args.seeds < 1:
            raise ValueError(f"--seeds must be >= 1, got {args.seeds}")
        config["seeds"] = args.seeds
    out = args.out or Path("runs") / "bench" / str(config.get("name", "bench"))
    run_benchmark(config, out, jobs=args.jobs, backend=args.backend, resume=args.resume,
                  progress=not args.quiet, tensorboard=not args.no_tensorboard)  # fmt: skip
    print((Path(out) / "ert.md").read_text(encoding="utf-8"))
    print(f"wrote {out}/results.csv, ert.md, ecdf*.png, curves.csv, runs.jsonl")
    return 0
