"""The harness's outputs from finished runs: results.csv, ert.md, headline.md, ratios.md, ECDF figures.

Every output is a function of the set of records alone (order-independent), so a resumed benchmark
writes the same files as an uninterrupted one.
"""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from trainers.experiments.bench.records import COLLAPSE_RATIO, RunRecord
from trainers.experiments.bench.statistics import best_ert, ecdf, ert, pooled, runtime_quantiles, triples

RESULT_COLUMNS = (
    "problem", "group", "dim", "strategy", "seed", "target", "level",
    "rollouts_mean", "rollouts_best", "spent", "stop", "collapsed",
)  # fmt: skip


def _sorted(records: Iterable[RunRecord]) -> list[RunRecord]:
    return sorted(records, key=lambda r: (r.group, r.dim, r.problem, r.strategy, r.seed))


def write_outputs(
    records: Sequence[RunRecord], out: Path, config: Mapping[str, Any], elapsed: float, jobs: int
) -> None:
    """results.csv, ert.md and the ECDF figures from the finished runs (order-independent)."""
    records = _sorted(records)
    write_results_csv(records, out / "results.csv")
    order = list(config["strategies"])
    groups = _groups(records, config)
    (out / "ert.md").write_text(ert_markdown(records, config, groups, order, elapsed, jobs), encoding="utf-8")
    headline = config.get("headline_targets", ("1%", "0.1%"))
    chosen = config.get("headline_groups")  # the README's columns; default every group and problem
    shown = {name: groups[name] for name in chosen if name in groups} if chosen else groups
    text = headline_markdown(records, shown, order, headline, problems=not chosen)
    (out / "headline.md").write_text(f"{run_times(records, elapsed, jobs)}\n\n{text}", encoding="utf-8")
    if config.get("ratios"):
        text = ratio_markdown(records, groups, config["ratios"], headline)
        (out / "ratios.md").write_text(text, encoding="utf-8")
    labels = config.get("ecdf_targets")
    plot_ecdf(records, out / "ecdf.png", f"{config['name']}: all problems", order, labels)
    for name, members in groups.items():
        chosen = [r for r in records if r.problem in members]
        plot_ecdf(chosen, out / f"ecdf_{_slug(name)}.png", f"{config['name']}: {name}", order, labels)


def run_times(records: Sequence[RunRecord], elapsed: float, jobs: int) -> str:
    """The sentence of runs and times that heads headline.md (README shows that file verbatim)."""
    cpu = sum(r.cpu_seconds for r in records)
    return (
        f"{len(records):,} runs; CPU time of all runs {cpu / 60:.1f} min; wall time of the invocation that "
        f"finished them {elapsed / 60:.1f} min with {jobs} parallel job{'s' * (jobs != 1)}."
    )


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in text).strip("_").lower()


def _groups(records: Sequence[RunRecord], config: Mapping[str, Any]) -> dict[str, set[str]]:
    """Configured groups, else the problems' own group labels (BBOB: function group and D), plus the
    ``merged_groups`` (name → list of those groups) of the config."""
    groups: dict[str, set[str]] = {}
    if config.get("groups"):
        groups = {name: set(members) for name, members in config["groups"].items()}
    else:
        for record in records:
            if record.group:
                groups.setdefault(record.group, set()).add(record.problem)
    for name, parts in config.get("merged_groups", {}).items():  # unions, e.g. one BBOB group over D
        groups[name] = set().union(*(groups.get(part, set()) for part in parts))
    return groups


def write_results_csv(records: Sequence[RunRecord], path: Path) -> None:
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(RESULT_COLUMNS)
        for r in records:
            for (label, level), hit_mean, hit_best in zip(r.targets, r.hits_mean, r.hits_best, strict=True):
                writer.writerow([
                    r.problem, r.group, r.dim, r.strategy, r.seed, label, f"{level:.10g}",
                    "" if hit_mean is None else hit_mean, "" if hit_best is None else hit_best,
                    r.spent, r.stop, int(r.collapsed),
                ])  # fmt: skip


def _fmt(value: float) -> str:
    if math.isinf(value):
        return "∞"
    return f"{value:.3g}" if value < 1e4 else f"{value:.2e}"


def _by(records: Iterable[RunRecord], *keys: str) -> dict[tuple, list[RunRecord]]:
    out: dict[tuple, list[RunRecord]] = {}
    for r in records:
        out.setdefault(tuple(getattr(r, k) for k in keys), []).append(r)
    return out


def ert_markdown(
    records: Sequence[RunRecord],
    config: Mapping[str, Any],
    groups: Mapping[str, set[str]],
    order: Sequence[str],
    elapsed: float,
    jobs: int,
) -> str:
    """Per problem: ERT (successes/runs) and median [IQR] per target; per group: pooled ERT / D; then
    premature-collapse rates and KL-guard rung shares per strategy."""
    cpu = sum(r.cpu_seconds for r in records)
    seeds = _seed_text(sorted({r.seed for r in records}))
    lines = [
        f"# {config['name']}: fixed-target results",
        "",
        f"Budget {config['budget_per_dim']:g} rollouts × D per run; seeds {seeds}; "
        "runtime = rollouts charged until the reward of the policy **mean** first reaches the target "
        "(the mean's own evaluation is not charged). ERT = rollouts of all runs (successes up to the hit) "
        "/ successes. Cells: ERT (successes/runs).",
        f"Wall time of this invocation {elapsed:.1f} s with {jobs} jobs; CPU time of all runs {cpu:.1f} s.",
        "",
    ]
    shown = config.get("table_targets")
    for (problem,), runs in _by(records, "problem").items():
        lines += _problem_table(problem, runs, order, shown)
    for name, members in groups.items():
        chosen = [r for r in records if r.problem in members]
        if chosen:
            lines += _group_table(name, chosen, order, shown)
    lines += _collapse_table(records, order)
    return "\n".join(lines) + "\n"


def _seed_text(seeds: Sequence[int]) -> str:
    seeds = list(seeds)
    if not seeds:
        return "none"
    if seeds == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}–{seeds[-1]} ({len(seeds)})"
    return ", ".join(map(str, seeds))


def _ordered(keys: Iterable[str], order: Sequence[str]) -> list[str]:
    rank = {k: i for i, k in enumerate(order)}
    return sorted(set(keys), key=lambda k: (rank.get(k, len(rank)), k))


def _shown(labels: Sequence[str], shown: Sequence[str] | None) -> list[tuple[int, str]]:
    return [(i, label) for i, label in enumerate(labels) if shown is None or label in shown]


def _problem_table(
    problem: str, runs: Sequence[RunRecord], order: Sequence[str], shown: Sequence[str] | None
) -> list[str]:
    columns = _shown([label for label, _ in runs[0].targets], shown)
    labels = [label for _, label in columns]
    header = (
        "| strategy | "
        + " | ".join(f"{t} ERT" for t in labels)
        + " | "
        + " | ".join(f"{t} median [IQR]" for t in labels)
        + " |"
    )
    lines = [f"## {problem} (D = {runs[0].dim})", "", header, "|---" * (1 + 2 * len(labels)) + "|"]
    per_strategy = _by(runs, "strategy")
    for name in _ordered((s for (s,) in per_strategy), order):
        chosen = per_strategy[(name,)]
        spent = [r.spent for r in chosen]
        erts, quants = [], []
        for i, _ in columns:
            hits = [r.hits_mean[i] for r in chosen]
            successes = sum(h is not None for h in hits)
            erts.append(f"{_fmt(ert(hits, spent))} ({successes}/{len(chosen)})")
            q1, q2, q3 = runtime_quantiles(hits)
            quants.append(f"{_fmt(q2)} [{_fmt(q1)}–{_fmt(q3)}]")
        lines.append(f"| {name} | " + " | ".join(erts) + " | " + " | ".join(quants) + " |")
    return [*lines, ""]


def _group_table(
    name: str, runs: Sequence[RunRecord], order: Sequence[str], shown: Sequence[str] | None
) -> list[str]:
    """Pooled over the group's problems: ERT/D = Σ (hit or spent)/D over runs / successes, per target."""
    labels = [label for label, _ in runs[0].targets]
    if any([label for label, _ in r.targets] != labels for r in runs):
        labels = sorted({label for r in runs for label, _ in r.targets})
    labels = [label for _, label in _shown(labels, shown)]
    lines = [
        f"## group {name}: pooled ERT / D ({len({r.problem for r in runs})} problems)",
        "",
        "| strategy | " + " | ".join(labels) + " |",
        "|---" * (1 + len(labels)) + "|",
    ]
    per_strategy = _by(runs, "strategy")
    for strategy in _ordered((s for (s,) in per_strategy), order):
        cells = []
        for label in labels:
            hits, spent = pooled(per_strategy[(strategy,)], label)
            cells.append(f"{_fmt(ert(hits, spent))} ({sum(h is not None for h in hits)}/{len(hits)})")
        lines.append(f"| {strategy} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def headline_markdown(
    records: Sequence[RunRecord],
    groups: Mapping[str, set[str]],
    order: Sequence[str],
    labels: Sequence[str],
    problems: bool = True,
) -> str:
    """The README's view: per target, one row per strategy and a column per group (pooled ERT / D) and,
    with ``problems``, per problem (ERT in rollouts); cells ERT (successes/runs), – where a column has
    no such target."""
    columns: list[tuple[str, list[RunRecord], bool]] = []
    for name, members in groups.items():
        chosen = [r for r in records if r.problem in members]
        if chosen:
            columns.append((f"{name} (ERT/D)", chosen, True))
    if problems:
        columns += [(problem, runs, False) for (problem,), runs in _by(records, "problem").items()]
    lines: list[str] = []
    for label in labels:
        lines += [f"### target {label}", "", "| strategy | " + " | ".join(c[0] for c in columns) + " |"]
        lines.append("|---" * (1 + len(columns)) + "|")
        for strategy in _ordered({r.strategy for r in records}, order):
            cells = [_headline_cell([r for r in runs if r.strategy == strategy], label, per_dim)
                     for _, runs, per_dim in columns]  # fmt: skip
            lines.append(f"| {strategy} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def _headline_cell(runs: Sequence[RunRecord], label: str, per_dim: bool) -> str:
    hits, spent = pooled(runs, label)
    if not hits:
        return "–"
    if not per_dim:  # one problem: rollouts, not per dimension
        hits = [None if h is None else h * runs[0].dim for h in hits]
        spent = [s * runs[0].dim for s in spent]
    return f"{_fmt(ert(hits, spent))} ({sum(h is not None for h in hits)}/{len(hits)})"


def ratio_markdown(
    records: Sequence[RunRecord],
    groups: Mapping[str, set[str]],
    ratios: Sequence[Mapping[str, Any]],
    labels: Sequence[str],
) -> str:
    """ERT ratios of strategies against references measured in the same run, per group and target.

    Each entry of ``ratios`` names ``strategy`` and ``reference`` (a label or a list of labels: the
    best, i.e. lowest, pooled ERT / D among them is taken, so "REPS' best N" or "pycma's best setting"
    is one entry) and an optional ``name``. A cell is ``ERT ratio (successes : reference successes)``;
    a ratio below 1 means the strategy is faster. ∞ when only the reference succeeds, 0 when only the
    strategy does, – when neither does.
    """
    lines = ["# ERT ratios (pooled ERT / D of the group; best of each list)", ""]
    names = [str(r.get("name", f"{_names(r['strategy'])} / {_names(r['reference'])}")) for r in ratios]
    group_runs = [(name, [r for r in records if r.problem in members]) for name, members in groups.items()]
    for label in labels:
        lines += [f"## target {label}", "", "| group | " + " | ".join(names) + " |"]
        lines.append("|---" * (1 + len(names)) + "|")
        for group, runs in group_runs:
            if not any(label in [t for t, _ in r.targets] for r in runs):
                continue
            cells = [_ratio_cell(runs, ratio, label) for ratio in ratios]
            lines.append(f"| {group} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def _names(value: str | Sequence[str]) -> str:
    return value if isinstance(value, str) else " | ".join(value)


def _ratio_cell(runs: Sequence[RunRecord], ratio: Mapping[str, Any], label: str) -> str:
    value, successes = best_ert(runs, ratio["strategy"], label)
    reference, reference_successes = best_ert(runs, ratio["reference"], label)
    counts = f"({successes} : {reference_successes})"
    if math.isinf(value) and math.isinf(reference):
        return f"– {counts}"
    if math.isinf(reference):
        return f"0 {counts}"
    return f"{'∞' if math.isinf(value) else f'{value / reference:.2f}'} {counts}"


def _collapse_table(records: Sequence[RunRecord], order: Sequence[str]) -> list[str]:
    per_strategy = _by(records, "strategy")
    rungs = sorted({g for r in records for g in r.guards})
    lines = [
        "## premature collapse and KL-guard rungs (all problems)",
        "",
        f"Collapsed = largest std < {COLLAPSE_RATIO:g} × initial before the mean reached the finest target. "
        "Rung shares are over all updates of all runs.",
        "",
        "| strategy | runs | collapsed | stopped by strategy | " + " | ".join(rungs) + " |",
        "|---" * (4 + len(rungs)) + "|",
    ]
    for name in _ordered((s for (s,) in per_strategy), order):
        runs = per_strategy[(name,)]
        total = sum(sum(r.guards.values()) for r in runs) or 1
        shares = [f"{100 * sum(r.guards.get(g, 0) for r in runs) / total:.1f} %" for g in rungs]
        collapsed = sum(r.collapsed for r in runs)
        stopped = sum(r.stop == "stopped" for r in runs)
        lines.append(
            f"| {name} | {len(runs)} | {collapsed} ({100 * collapsed / len(runs):.0f} %) | {stopped} | "
            + " | ".join(shares) + " |"
        )  # fmt: skip
    return [*lines, ""]


#: One colour map per strategy family; darker = larger N (in the order of the line-up).
FAMILY_COLOURS = {
    "reps": "Blues", "ndreps": "Greens", "dreps": "Reds", "cmaes": "Purples", "lra": "Oranges",
    "sep": "YlOrBr", "random": "Greys",
}  # fmt: skip


def _family(name: str) -> str:
    """A label's family: its prefix before the first "-" or "+" (``dreps-N20``, ``dreps+rate`` → dreps)."""
    return re.split(r"[-+]", name, maxsplit=1)[0]


def _line_style(name: str, names: Sequence[str], plt: Any) -> tuple[Any, str]:
    """Colour by family, shade and line style by position in the family; pycma dashed. Families without
    a colour of their own (a config's custom labels) take distinct colours of ``tab10``."""
    family = _family(name)
    members = [n for n in names if _family(n) == family]
    index = members.index(name)
    if family not in FAMILY_COLOURS:
        others = list(dict.fromkeys(_family(n) for n in names if _family(n) not in FAMILY_COLOURS))
        return plt.get_cmap("tab10")(others.index(family) % 10), ("-", "--", "-.", ":")[index % 4]
    shade = 0.45 + 0.5 * index / max(len(members) - 1, 1)
    dashed = family in ("cmaes", "lra", "sep")  # the CMA-ES families
    style = "--" if dashed else ("-", "-.", ":")[index % 3] if len(members) > 4 else "-"
    return plt.get_cmap(FAMILY_COLOURS[family])(shade if family != "random" else 0.6), style


def plot_ecdf(
    records: Sequence[RunRecord],
    path: Path,
    title: str,
    order: Sequence[str],
    labels: Sequence[str] | None = None,
) -> None:
    """Runtime ECDF per strategy over (problem, target, seed) triples, against rollouts / D (log x)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    per_strategy = triples(records, labels=labels)
    figure, axis = plt.subplots(figsize=(8, 5))
    largest = max((r.budget / r.dim for r in records), default=10.0)
    names = _ordered(per_strategy, order)
    for name in names:
        x, y = ecdf(per_strategy[name])
        # runtime 0 (the initial mean already there) sits at the left edge of the log axis
        xs = np.concatenate([[0.5], np.maximum(x, 0.5), [largest]])
        ys = np.concatenate([[0.0], y, [y[-1] if len(y) else 0.0]])
        colour, style = _line_style(name, names, plt)
        axis.step(xs, ys, where="post", label=name, color=colour, linestyle=style)
    n_triples = len(next(iter(per_strategy.values()), []))
    axis.set(
        xscale="log", xlabel="rollouts / D", ylabel="fraction of (problem, target, seed) reached",
        ylim=(0, 1), title=f"{title} ({n_triples} triples per strategy)",
    )  # fmt: skip
    axis.grid(True, which="both", alpha=0.3)
    axis.legend(fontsize="x-small", ncol=2, loc="upper left")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
