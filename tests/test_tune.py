"""``dreps-gym tune``: studies shared by processes, a killed process, refused settings, the best row."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from trainers.cli import main
from trainers.experiments.tune import SEARCH_SPACE, check_space, make_storage, suggest
from trainers.experiments.zoo import zoo_config

optuna = pytest.importorskip("optuna")

ROOT = Path(__file__).resolve().parents[1]
ENV = "Pendulum-v1"  # 200-step episodes: a trial of 20 episodes takes about a second
ENV_VARS = {**os.environ, "PYTHONPATH": str(ROOT), "OPENBLAS_NUM_THREADS": "1"}


def tune_command(out: Path, *extra: str, trials: int = 2, budget: int = 20) -> list[str]:
    """The command line; ``[3:]`` of it is ``main``'s argv."""
    return [
        sys.executable, "-m", "dreps_gym", "tune", "--env", ENV, "--strategy", "dreps",
        "--trials", str(trials), "--budget", str(budget), "--out", str(out), "--final-episodes", "10", *extra,
    ]  # fmt: skip


def load(storage: str, study: str = f"{ENV}-dreps") -> object:
    return optuna.load_study(study_name=study, storage=make_storage(storage))


def states(study: object) -> list[str]:
    return [t.state.name for t in study.trials]


@pytest.mark.parametrize("kind", ["sqlite", "journal"])
def test_two_concurrent_processes_add_their_trials_to_one_study(kind: str, tmp_path: Path) -> None:
    """A ``tune`` subprocess and this process, at once, on one storage and study."""
    storage = (
        f"sqlite:///{tmp_path / 'shared.db'}" if kind == "sqlite" else f"journal:{tmp_path / 'shared.log'}"
    )
    other = subprocess.Popen(
        tune_command(tmp_path / "out1", "--storage", storage, "--seed", "1"),
        env=ENV_VARS, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert main(tune_command(tmp_path / "out0", "--storage", storage, "--seed", "0")[3:]) == 0
    finally:
        _, err = other.communicate(timeout=120)
    assert other.returncode == 0, err
    study = load(storage)
    assert sorted(t.number for t in study.trials) == [0, 1, 2, 3]  # none lost, none twice
    assert all(state in ("COMPLETE", "PRUNED") for state in states(study))
    assert study.user_attrs["budget"] == 20 and study.user_attrs["strategy"] == "dreps"
    assert study.user_attrs["final_episodes"] == 10


def test_the_best_row_trains_unchanged_and_a_rerun_goes_on(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    """The written row is a per-env table ``train --env --hyperparams`` reads; a second run adds trials."""
    out = tmp_path / "out"
    assert main(tune_command(out, trials=2)[3:]) == 0
    assert main(tune_command(out, trials=1)[3:]) == 0
    study = load(f"sqlite:///{out / 'study.db'}")
    assert len(study.trials) == 3
    for trial in study.trials:  # the pruner compares points 1-4 of every trial, whatever its batch size
        assert set(trial.intermediate_values) <= {1, 2, 3, 4}
        assert trial.state.name == "PRUNED" or set(trial.intermediate_values) == {1, 2, 3, 4}
    best = study.best_trial.params
    config, source = zoo_config(ENV, "dreps", table_path=out / "hyperparams.yml")
    assert source == "table" and config["total_timesteps"] == 20
    assert config["init_std"] == best["init_std"] and config["n_rollouts"] == best["n_rollouts"]
    assert config["strategies"]["dreps"]["epsilon"] == best["epsilon"]
    assert config["strategies"]["dreps"]["n_reuse"] == best["reuse_factor"] * best["n_rollouts"]
    assert config["strategies"]["dreps"]["restarts"] == (9 if best["restarts"] else 0)
    capsys.readouterr()
    trained = ["train", "--env", ENV, "--strategy", "dreps", "--hyperparams", str(out / "hyperparams.yml")]
    assert main([*trained, "--out", str(tmp_path / "runs")]) == 0
    assert f"n_reuse': {best['reuse_factor'] * best['n_rollouts']}" in capsys.readouterr().out


def test_a_killed_process_loses_only_its_running_trial(tmp_path: Path) -> None:
    out = tmp_path / "out"
    storage = f"sqlite:///{out / 'study.db'}"
    command = tune_command(out, trials=20, budget=100)
    process = subprocess.Popen(command, env=ENV_VARS, cwd=tmp_path, stdout=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:  # wait for a finished trial and a running one
        time.sleep(0.2)
        if (out / "study.db").exists():
            seen = states(load(storage)) if optuna.get_all_study_names(make_storage(storage)) else []
            if "RUNNING" in seen and len(seen) >= 2:
                break
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=30)
    before = load(storage).trials
    killed = [t.number for t in before if t.state.name == "RUNNING"]
    finished = [t.number for t in before if t.state.name in ("COMPLETE", "PRUNED")]
    assert len(killed) == 1 and finished, states(load(storage))
    assert main(tune_command(out, trials=1, budget=100)[3:]) == 0  # the same command, run again
    after = {t.number: t.state.name for t in load(storage).trials}
    assert after[killed[0]] in ("RUNNING", "FAIL")  # never counted as a result
    assert all(after[n] in ("COMPLETE", "PRUNED") for n in finished)
    assert sum(state in ("COMPLETE", "PRUNED") for state in after.values()) == len(finished) + 1


def test_a_study_refuses_other_settings_and_bad_input_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    storage = f"sqlite:///{tmp_path / 's.db'}"
    study = optuna.create_study(study_name=f"{ENV}-dreps", storage=make_storage(storage))
    for key, value in {"env": ENV, "budget": 60, "strategy": "dreps"}.items():
        study.set_user_attr(key, value)
    cases = {
        ("--storage", storage): f"study '{ENV}-dreps' was made with budget 60; this command has 20",
        ("--strategy", "ppo"): "--strategy: 'ppo' has no search space; choose from dreps, ndreps",
        ("--storage", "nonsense"): "--storage: 'nonsense' is neither an RDB URL",
        ("--n-jobs", "65"): "--n-jobs: at most 64 trials at once, got 65",
        ("--final-episodes", "0"): "--final-episodes: must be >= 1, got 0",
        (
            "--storage",
            "sqlite:////no/such/folder/x.db",
        ): "--storage: cannot open sqlite:////no/such/folder/x.db",
        ("--storage", "postgresql+nodriver://h/db"): "--storage: cannot open postgresql+nodriver://h/db",
        ("--storage", f"journal:{tmp_path / 'none' / 'j.log'}"): "--storage: journal:",
    }
    for extra, message in cases.items():
        code = main(tune_command(tmp_path / "out", *extra, trials=1)[3:])
        err = capsys.readouterr().err
        assert code == 2 and len(err.strip().splitlines()) == 1 and message in err, err
    assert len(load(storage).trials) == 0  # nothing ran into the refused study


def test_the_search_space_is_checked_and_ars_draws_n_top_within_n_delta() -> None:
    with pytest.raises(ValueError, match="'epsilom' is not a parameter of dreps"):
        check_space("dreps", {"epsilom": ("log", 0.1, 1.0)})
    with pytest.raises(ValueError, match=r"must be \(log, low, high\) with 0 < low <= high"):
        check_space("cmaes", {"init_std": ("log", 0.0, 1.0)})
    for name in SEARCH_SPACE:
        if name != "ars":  # the next test (it needs sb3-contrib)
            check_space(name, SEARCH_SPACE[name])
    study = optuna.create_study(sampler=optuna.samplers.TPESampler(seed=0, n_startup_trials=5))
    for _ in range(15):
        trial = study.ask()
        values = suggest(trial, "ars")
        assert 1 <= values["n_top"] <= values["n_delta"]
        study.tell(trial, -abs(values["n_delta"] - 8))


def test_a_missing_optuna_names_the_tune_extra(tmp_path: Path) -> None:
    blocker = tmp_path / "blocked" / "optuna"
    blocker.mkdir(parents=True)
    (blocker / "__init__.py").write_text("raise ModuleNotFoundError('no optuna', name='optuna')\n")
    env = {**ENV_VARS, "PYTHONPATH": os.pathsep.join([str(blocker.parent), str(ROOT)])}
    result = subprocess.run(
        tune_command(tmp_path / "o"), env=env, capture_output=True, text=True, check=False
    )
    assert result.returncode == 2
    assert result.stderr.strip() == (
        "dreps-gym: error: tune (hyperparameter studies): optuna is not installed; install it with: "
        'pip install "dreps-gym[tune]"'
    )


def test_the_ars_space_names_keywords_of_sb3_contribs_ars() -> None:
    pytest.importorskip("sb3_contrib")
    check_space("ars", SEARCH_SPACE["ars"])
    with pytest.raises(ValueError, match="'n_directions' is not a parameter of ars"):
        check_space("ars", {"n_directions": ("int", 1, 8)})
