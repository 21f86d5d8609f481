"""Learning-curve figures: the one implementation behind ``compare``'s ``curves.png``, ``train``'s
``curve.png`` and the ``plot`` command.

Figures are drawn from ``curves.csv`` rows (or the same columns in memory), never from a live run, so a
finished folder can be re-drawn with another axis or statistic without re-running anything.

Choices, and why:

- the default statistic is the **median with an inter-quartile band**: rewards are bounded above (the
  optimum) and one failed seed is an outlier, so mean ± 2 std would draw a band above the best possible
  reward and let a single seed set its width;
- the optimum (when the env knows it), the demonstration's reward (tasks that start from one) and the
  success threshold are drawn as reference lines: a run ending below its demonstration shows;
- a strategy has one colour and line style everywhere (:func:`strategy_style`, by name, not by its
  position in a figure), so DREPS is the same colour in every figure;
- the legend sits below the axes, off the data; strategies differ in colour *and* line style, so
  overlapping curves stay distinguishable (also in grey print);
- on the ``env_steps`` and ``wall_time`` axes seeds do not share x values: the statistic is taken per
  update and drawn at the median x of the seeds for that update.
"""

from __future__ import annotations

import csv
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

X_AXES: dict[str, str] = {
    "rollouts": "rollouts",
    "updates": "policy updates",
    "env_steps": "environment steps",
    "wall_time": "wall time (s)",
}
STATS: dict[str, str] = {
    "median-iqr": "median, IQR band",
    "mean-2std": "mean ± 2 std",
    "seeds": "one line per seed",
}
_COLUMNS = ("update", "rollouts", "reward", "env_steps", "wall_time")
#: Filled only where the policy mean was scored, and the best sample where the run saw its samples; an
#: empty cell reads as NaN.
_SCORE_COLUMNS = ("eval_mean", "eval_std", "eval_episodes", "best_sample")
#: The Gymnasium sweeps of an earlier script named the rollouts column ``episodes`` (one rollout is one
#: episode on those envs); their committed curves.csv files read as any other.
_RENAMED = {"episodes": "rollouts"}
_LINE_STYLES = ("-", "--", "-.", ":")
#: Fixed styles of the built-in strategies and agents (matplotlib's tab10 colours); other names get a
#: colour and line style from a hash of the name, the same in every figure.
STYLES: dict[str, tuple[str, str]] = {
    "reps": ("C0", "--"),
    "ndreps": ("C1", "-."),
    "dreps": ("C2", "-"),
    "cmaes": ("C3", ":"),
    "random": ("C7", "--"),
    "ppo": ("C4", "-."),
    "a2c": ("C5", ":"),
    "sac": ("C6", "--"),
    "td3": ("C8", "-."),
    "ars": ("C9", ":"),
}


@dataclass
class Curve:
    """One run's learning curve: per update (0 = the initial policy), the columns of ``curves.csv``."""

    strategy: str
    seed: int
    columns: dict[str, np.ndarray]

    @property
    def reward(self) -> np.ndarray:
        return self.columns["reward"]

    @property
    def evaluated(self) -> bool:
        """True when the policy mean was scored over evaluation episodes (step envs)."""
        return "eval_mean" in self.columns and bool(np.any(np.isfinite(self.columns["eval_mean"])))

    def scored(self) -> Curve:
        """This run as its scores: the evaluated points only, their ``reward`` the evaluation mean.

        A step env's ``reward`` column is one training episode of the policy mean (noisy, the batch's
        own start); its score is ``eval_mean``, which every table and figure then reads. Runs that were
        never evaluated (the project's parameter-space tasks, whose reward is the score) are returned
        as they are.
        """
        if not self.evaluated:
            return self
        keep = np.isfinite(self.columns["eval_mean"])
        columns = {name: values[keep] for name, values in self.columns.items()}
        columns["reward"] = columns["eval_mean"]
        return Curve(self.strategy, self.seed, columns)


@dataclass
class Panel:
    """One axes of a figure: the curves of one run folder and its reference lines."""

    title: str
    curves: list[Curve]
    threshold: float | None = None
    optimum: float | None = None
    notes: list[str] = field(default_factory=list)
    #: Further reference lines, label -> reward (e.g. ``{"demonstration": -0.0242}``).
    references: dict[str, float] = field(default_factory=dict)


def strategy_style(name: str) -> tuple[str, str]:
    """``(colour, line style)`` of a strategy, by its name alone (see :data:`STYLES`)."""
    import zlib

    key = name.lower()
    if key in STYLES:
        return STYLES[key]
    code = zlib.crc32(key.encode("utf-8"))
    return f"C{code % 10}", _LINE_STYLES[(code // 10) % len(_LINE_STYLES)]


def read_curves(path: str | Path) -> list[Curve]:
    """The runs of a ``curves.csv``. Files from before ``env_steps``/``wall_time`` existed still load
    (those columns are then absent, and only the ``rollouts``/``updates`` axes can be drawn), and so do
    those naming the rollouts ``episodes`` (:data:`_RENAMED`)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"no curves.csv at {path}")
    rows: dict[tuple[str, int], list[dict[str, str]]] = {}
    with path.open(newline="", encoding="utf-8") as handle:
        reader = csv.DictReader(handle)
        if reader.fieldnames is not None and "rollouts" not in reader.fieldnames:
            reader.fieldnames = [_RENAMED.get(name, name) for name in reader.fieldnames]
        missing = {"strategy", "seed", "update", "rollouts", "reward"} - set(reader.fieldnames or ())
        if missing:
            raise ValueError(f"{path}: not a curves.csv (missing columns {', '.join(sorted(missing))})")
        for row in reader:
            if None in row.values():  # a torn last line of an interrupted write
                continue
            rows.setdefault((row["strategy"], int(row["seed"])), []).append(row)
    curves = []
    for (strategy, seed), run in rows.items():
        run.sort(key=lambda r: int(r["update"]))
        columns = {
            name: np.array([float(r[name]) for r in run]) for name in _COLUMNS if _has_column(run, name)
        }
        for name in _SCORE_COLUMNS:
            if any(row.get(name) not in (None, "") for row in run):
                columns[name] = np.array([float(r.get(name) or "nan") for r in run])
        curves.append(Curve(strategy, seed, columns))
    return curves


def _has_column(run: Sequence[Mapping[str, str]], name: str) -> bool:
    """True when every row of the run has a value in column ``name``."""
    return all(row.get(name) not in (None, "") for row in run)


def strategy_order(curves: Iterable[Curve]) -> list[str]:
    """Strategies in order of first appearance (the config's order, as compare writes them)."""
    return list(dict.fromkeys(c.strategy for c in curves))


def plot_panels(
    panels: Sequence[Panel],
    out: str | Path,
    x: str = "rollouts",
    stat: str = "median-iqr",
    strategies: Sequence[str] | None = None,
    order: Sequence[str] = (),
) -> Path:
    """Draw one panel per run folder side by side into ``out``; return the path written.

    ``strategies`` selects (default: all present); ``order`` ranks them (colours, legend), e.g. the
    config's order, others following in order of appearance. ``out``'s folder is created; its suffix
    names the format, and a name without one gets ``.png`` (the path returned says so).
    """
    import matplotlib.pyplot as plt

    from trainers.experiments.folders import output_file

    out = output_file(Path(out))
    out = out if out.suffix else out.with_name(f"{out.name}.png")
    figure = draw_panels(panels, x, stat, strategies, order)
    figure.savefig(out, dpi=110)
    plt.close(figure)
    return out


def draw_panels(
    panels: Sequence[Panel],
    x: str = "rollouts",
    stat: str = "median-iqr",
    strategies: Sequence[str] | None = None,
    order: Sequence[str] = (),
) -> Figure:
    """The figure of :func:`plot_panels`, not yet saved (tests inspect its artists)."""
    if x not in X_AXES:
        raise ValueError(f"x must be one of {', '.join(X_AXES)}, got {x!r}")
    if stat not in STATS:
        raise ValueError(f"stat must be one of {', '.join(STATS)}, got {stat!r}")
    if not panels:
        raise ValueError("panels must not be empty")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ranked = list(order)
    names = sorted(
        _selected(panels, strategies), key=lambda n: ranked.index(n) if n in ranked else len(ranked)
    )
    styles = {name: strategy_style(name) for name in names}
    figure, axes = plt.subplots(
        1, len(panels), figsize=(6.4 * len(panels), 5.0), squeeze=False, layout="constrained"
    )
    for axis, panel in zip(axes[0], panels, strict=True):
        _draw_panel(axis, panel, x, stat, names, styles)
    handles, labels = _legend_entries(axes[0])
    if labels:  # nothing drawn has a label (no curve, no reference line): no legend, not one of 0 columns
        figure.legend(handles, labels, loc="outside lower center", ncol=min(len(labels), 4), fontsize="small")
    return figure


def _selected(panels: Sequence[Panel], strategies: Sequence[str] | None) -> list[str]:
    present = strategy_order(c for p in panels for c in p.curves)
    if strategies is None:
        return present
    unknown = sorted(set(strategies) - set(present))
    if unknown:
        raise ValueError(f"strategy not in the curves: {', '.join(unknown)} (present: {', '.join(present)})")
    return [s for s in present if s in strategies]


def _draw_panel(
    axis: Axes, panel: Panel, x: str, stat: str, names: list[str], styles: dict[str, tuple[str, str]]
) -> None:
    curves = [c.scored() for c in panel.curves]
    evaluated = bool(curves) and all(c.evaluated for c in curves)
    for name in names:
        runs = [c for c in curves if c.strategy == name]
        if runs:
            _draw_strategy(
                axis, runs, x, stat, f"{name} ({len(runs)} seed{'s' * (len(runs) > 1)})", styles[name]
            )
    if panel.optimum is not None:
        label = f"optimum ({panel.optimum:.4g})"
        axis.axhline(panel.optimum, color="0.35", linestyle=(0, (6, 3)), linewidth=1.0, label=label)
    if panel.threshold is not None:
        label = f"threshold ({panel.threshold:.4g})"
        axis.axhline(panel.threshold, color="k", linestyle=":", linewidth=1.0, label=label)
    for name, value in panel.references.items():
        axis.axhline(value, color="0.55", linestyle=(0, (1, 2)), linewidth=1.2, label=f"{name} ({value:.4g})")
    single = all(sum(c.strategy == n for c in panel.curves) <= 1 for n in names)
    title = panel.title if single else f"{panel.title}: {STATS[stat]}"  # one run: no statistic to name
    ylabel = "evaluation return of the policy mean" if evaluated else "reward of the policy mean"
    axis.set(xlabel=X_AXES[x], ylabel=ylabel, title=title)
    axis.grid(alpha=0.3)


def _x_values(run: Curve, x: str) -> np.ndarray:
    if x == "updates":
        return run.columns["update"]
    if x not in run.columns:
        raise ValueError(
            f"x: this curves.csv has no {x!r} column (written before it existed); use rollouts or updates"
        )
    return run.columns[x]


def _draw_strategy(
    axis: Axes, runs: list[Curve], x: str, stat: str, label: str, style: tuple[str, str]
) -> None:
    colour, line_style = style
    if stat == "seeds":
        for k, run in enumerate(runs):
            shown = label if k == 0 else None
            axis.plot(
                _x_values(run, x), run.reward, color=colour, linestyle=line_style, alpha=0.7, label=shown
            )
        return
    length = min(len(run.reward) for run in runs)
    rewards = np.array([run.reward[:length] for run in runs])
    xs = np.median(np.array([_x_values(run, x)[:length] for run in runs]), axis=0)
    if stat == "median-iqr":
        centre = np.median(rewards, axis=0)
        low, high = np.percentile(rewards, [25, 75], axis=0)
    else:
        centre, spread = rewards.mean(axis=0), 2.0 * rewards.std(axis=0)
        low, high = centre - spread, centre + spread
    axis.plot(xs, centre, color=colour, linestyle=line_style, linewidth=1.6, label=label)
    axis.fill_between(xs, low, high, color=colour, alpha=0.15, linewidth=0)


def _legend_entries(axes: Iterable[Axes]) -> tuple[list[object], list[str]]:
    """One legend entry per label over all panels (the reference lines' values may differ per panel)."""
    entries: dict[str, object] = {}
    for axis in axes:
        for handle, label in zip(*axis.get_legend_handles_labels(), strict=True):
            entries.setdefault(label, handle)
    return list(entries.values()), list(entries)
