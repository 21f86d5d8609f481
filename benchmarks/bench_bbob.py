"""COCO/BBOB with the fixed-target harness: the whole of configs/bench_bbob.yaml, or a subset of it.

    python benchmarks/bench_bbob.py --out runs/bench/bbob                      # f1-f24, D 2 5 10, 5 instances
    python benchmarks/bench_bbob.py --dims 2 5 --strategies dreps-N20 reps-N20 cmaes-default
    python benchmarks/bench_bbob.py --resume --out runs/bench/bbob              # continue an interrupted run
    python benchmarks/bench_bbob.py --cocopp --out runs/bench/bbob              # then COCO's own report

Prints the wall time and the summed CPU time of the runs (the machine may be shared).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

# Before numpy loads: a multi-threaded OpenBLAS on a busy machine makes each tiny solve ~10⁴× slower.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from trainers.experiments.bench.config import load_bench_config, normalise_config
from trainers.experiments.bench.running import run_benchmark

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "bench_bbob.yaml"


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--out", type=Path, default=Path("runs/bench/bbob"))
    parser.add_argument("--dims", type=int, nargs="+", help="dimensions (default: the config's)")
    parser.add_argument("--functions", type=int, nargs="+", help="bbob functions (default: 1-24)")
    parser.add_argument("--instances", type=int, nargs="+", help="instances (default: 1-5)")
    parser.add_argument("--strategies", nargs="+", help="strategy labels of the standard line-up")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--resume", action="store_true")
    parser.add_argument("--cocopp", action="store_true", help="run cocopp on every strategy's data folder")
    args = parser.parse_args()
    config = load_bench_config(CONFIG)
    for key, value in (
        ("dimensions", args.dims),
        ("functions", args.functions),
        ("instances", args.instances),
    ):
        if value:
            config["bbob"][key] = value
    if args.strategies:
        standard = normalise_config(config)["strategies"]
        config["strategies"] = {label: standard[label] for label in args.strategies}
    started = time.perf_counter()
    records = run_benchmark(config, args.out, jobs=args.jobs, resume=args.resume, tensorboard=False)
    wall = time.perf_counter() - started
    cpu = sum(r.cpu_seconds for r in records)
    print(f"{len(records)} runs; wall {wall:.0f} s with {args.jobs} jobs; CPU of the runs {cpu:.0f} s")
    if args.cocopp:
        folders = sorted(str(p) for p in (args.out / "exdata").iterdir() if p.is_dir())
        subprocess.run([sys.executable, "-m", "cocopp", "-o", str(args.out / "ppdata"), *folders], check=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
