"""The paper's tasks in the fixed-target harness: configs/bench_paper.yaml (2-D and N-D eq. 12) and
configs/bench_wam.yaml (bottles, circle), written to docs/results/bench/{paper,wam}/.

    python benchmarks/bench_fixed_target.py                 # both, 20 seeds
    python benchmarks/bench_fixed_target.py --only paper --seeds 5
    python benchmarks/bench_fixed_target.py --resume        # continue an interrupted run

Prints the wall time and the summed CPU time of the runs (the machine may be shared).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

# Before numpy loads: a multi-threaded OpenBLAS on a busy machine makes each tiny solve ~10⁴× slower.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from trainers.experiments.bench.config import load_bench_config
from trainers.experiments.bench.running import run_benchmark

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = {"paper": ROOT / "configs" / "bench_paper.yaml", "wam": ROOT / "configs" / "bench_wam.yaml"}


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--only", choices=sorted(CONFIGS), help="run one config")
    parser.add_argument("--seeds", type=int, help="seeds 0..N-1 (default: the config's)")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "results" / "bench")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--resume", action="store_true")
    args = parser.parse_args()
    for name in [args.only] if args.only else list(CONFIGS):
        config = load_bench_config(CONFIGS[name])
        if args.seeds:
            config["seeds"] = args.seeds
        started = time.perf_counter()
        records = run_benchmark(
            config, args.out / name, jobs=args.jobs, resume=args.resume, tensorboard=False
        )
        wall = time.perf_counter() - started
        cpu = sum(r.cpu_seconds for r in records)
        print(f"{name}: {len(records)} runs; wall {wall:.0f} s ({args.jobs} jobs); CPU {cpu:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
