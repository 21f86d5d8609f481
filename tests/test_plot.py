"""Figures: ``plot`` re-draws stored ``curves.csv`` files (old and new columns), and the default figure is
honest — median and IQR inside the data, optimum and threshold drawn, legend off the axes, strategies
told apart by line style."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from matplotlib.collections import PolyCollection
from PIL import Image

from trainers.cli import main
from trainers.experiments.plotting import Panel, draw_panels, read_curves

OPTIMUM, THRESHOLD = -10.98, -11.53
OLD_HEADER = "strategy,seed,update,rollouts,reward"
NEW_HEADER = OLD_HEADER + ",env_steps,wall_time"


def tiny_csv(new_columns: bool = True) -> str:
    """Three strategies × five seeds × four updates; seed 4 of reps fails far below the others."""
    lines = [NEW_HEADER if new_columns else OLD_HEADER]
    for k, strategy in enumerate(("reps", "dreps", "cmaes")):
        for seed in range(5):
            for update in range(4):
                reward = -22.5 + update * (3.0 + k) - 0.1 * seed
                reward = min(reward, -11.0) if seed < 4 or strategy != "reps" else -40.0
                row = f"{strategy},{seed},{update},{10 * update},{reward:.6g}"
                lines.append(row + (f",{50 * update},{0.1 * update * (k + 1):.3f}" if new_columns else ""))
    return "\n".join(lines) + "\n"


def run_dir(tmp_path: Path, name: str, new_columns: bool = True) -> Path:
    folder = tmp_path / name
    folder.mkdir()
    (folder / "curves.csv").write_text(tiny_csv(new_columns), encoding="utf-8")
    meta = {"name": name, "threshold": THRESHOLD, "optimum": OPTIMUM}
    (folder / "run.json").write_text(json.dumps(meta), encoding="utf-8")
    return folder


@pytest.mark.parametrize("x", ["rollouts", "updates", "env_steps", "wall_time"])
@pytest.mark.parametrize("stat", ["median-iqr", "mean-2std", "seeds"])
def test_plot_redraws_a_stored_csv(tmp_path: Path, x: str, stat: str) -> None:
    folder = run_dir(tmp_path, "tiny")
    out = tmp_path / f"{x}-{stat}.png"
    assert main(["plot", str(folder), "--x", x, "--stat", stat, "--out", str(out)]) == 0
    assert out.stat().st_size > 10_000


def test_plot_puts_folders_side_by_side_and_selects_strategies(tmp_path: Path) -> None:
    one, two = run_dir(tmp_path, "first"), run_dir(tmp_path, "second", new_columns=False)
    assert main(["plot", str(one), "--out", str(tmp_path / "one.png")]) == 0
    assert main(["plot", str(one), str(two), "--strategy", "DREPS", "--out", str(tmp_path / "two.png")]) == 0
    width_one = Image.open(tmp_path / "one.png").size[0]
    assert Image.open(tmp_path / "two.png").size[0] == pytest.approx(2 * width_one, rel=0.02)
    assert main(["plot", str(one)]) == 0 and (one / "curves_rollouts_median-iqr.png").is_file()


def test_plot_errors_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    old = run_dir(tmp_path, "old", new_columns=False)
    assert main(["plot", str(old), "--x", "wall_time"]) == 2  # an old CSV has no wall_time column
    assert "x: this curves.csv has no 'wall_time' column" in capsys.readouterr().err
    assert main(["plot", str(old), "--strategy", "ppo"]) == 2
    assert "strategy not in the curves: ppo" in capsys.readouterr().err
    assert main(["plot", str(tmp_path / "nowhere")]) == 2
    assert "no curves.csv" in capsys.readouterr().err


def test_default_figure_is_median_iqr_with_reference_lines_and_legend_below(tmp_path: Path) -> None:
    curves = read_curves(run_dir(tmp_path, "tiny") / "curves.csv")
    figure = draw_panels([Panel("tiny", curves, THRESHOLD, OPTIMUM)])
    (axis,) = figure.axes
    best = max(float(c.reward.max()) for c in curves)
    bands = [a for a in axis.collections if isinstance(a, PolyCollection)]
    assert len(bands) == 3
    assert all(band.get_paths()[0].vertices[:, 1].max() <= best + 1e-9 for band in bands)  # IQR stays inside
    reps_line = next(line for line in axis.lines if line.get_label().startswith("reps"))
    assert reps_line.get_ydata()[-1] == pytest.approx(-13.7)  # the median ignores the one failed seed
    levels = {round(float(line.get_ydata()[0]), 2) for line in axis.lines if len(set(line.get_ydata())) == 1}
    assert {OPTIMUM, THRESHOLD} <= levels
    styles = [
        line.get_linestyle()
        for line in axis.lines
        if line.get_label().split(" ")[0] in ("reps", "dreps", "cmaes")
    ]
    assert len(set(styles)) == 3
    figure.canvas.draw()
    (legend,) = figure.legends
    assert legend.get_window_extent().y1 <= axis.get_window_extent().y0  # below the axes, off the data
    texts = [t.get_text() for t in legend.get_texts()]
    assert "reps (5 seeds)" in texts and any(t.startswith("optimum") for t in texts)


def test_mean_band_would_cross_the_optimum_where_the_median_band_does_not(tmp_path: Path) -> None:
    """Why the default changed: one failed seed widens mean ± 2 std beyond the best possible reward."""
    curves = read_curves(run_dir(tmp_path, "tiny") / "curves.csv")
    reps = np.array([c.reward for c in curves if c.strategy == "reps"])
    assert reps.mean(axis=0)[-1] + 2 * reps.std(axis=0)[-1] > OPTIMUM
    assert np.percentile(reps, 75, axis=0)[-1] <= OPTIMUM


def test_plot_out_into_a_missing_folder_creates_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = run_dir(tmp_path, "tiny")
    out = tmp_path / "figures" / "nested" / "tiny.png"
    assert main(["plot", str(folder), "--out", str(out)]) == 0
    assert out.stat().st_size > 10_000 and capsys.readouterr().out.strip() == f"wrote {out}"


def test_plot_says_exactly_which_file_it_wrote(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``--out DIR`` writes the default name inside DIR; a name without a suffix gets ``.png``, and the
    message names the file on disk."""
    folder, figures = run_dir(tmp_path, "tiny"), tmp_path / "figures"
    figures.mkdir()
    assert main(["plot", str(folder), "--out", str(figures), "--x", "updates"]) == 0
    written = figures / "curves_updates_median-iqr.png"
    assert capsys.readouterr().out.strip() == f"wrote {written}" and written.stat().st_size > 10_000
    assert not (tmp_path / "figures.png").exists()
    assert main(["plot", str(folder), "--out", str(tmp_path / "bare")]) == 0
    assert capsys.readouterr().out.strip() == f"wrote {tmp_path / 'bare.png'}"
    assert (tmp_path / "bare.png").is_file()


def test_plot_of_a_header_only_csv_or_a_deep_run_json_is_one_line(
    tmp_path: Path, error_line: Callable[[], str]
) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "curves.csv").write_text(NEW_HEADER + "\n", encoding="utf-8")
    assert main(["plot", str(empty)]) == 2
    assert "holds no run (a header and no rows)" in error_line()
    deep = run_dir(tmp_path, "deep")
    (deep / "run.json").write_text("[" * 100_000 + "]" * 100_000, encoding="utf-8")
    assert main(["plot", str(deep)]) == 2
    assert "run.json: nested too deeply" in error_line()
    (deep / "run.json").write_text(json.dumps({"threshold": "high"}), encoding="utf-8")
    assert main(["plot", str(deep)]) == 2
    assert "threshold must be a finite number" in error_line()


def test_plot_out_onto_a_file_of_a_folder_is_one_line(tmp_path: Path, error_line: Callable[[], str]) -> None:
    folder = run_dir(tmp_path, "tiny")
    (tmp_path / "a_file").write_text("x", encoding="utf-8")
    assert main(["plot", str(folder), "--out", str(tmp_path / "a_file" / "x.png")]) == 2
    assert "a_file is a file, not a folder" in error_line()
