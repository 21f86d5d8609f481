"""DREPS and nDREPS as ask/tell strategies: REPS plus repulsive and attractive clusters of the rollouts.

The clusters (:func:`dreps_gym.cluster_samples`) and the dual with their constraints
(:func:`dreps_gym.update_policy`) are the core's; this module chooses them per update, adds the
converged optima of earlier restarts as repulsors when asked, and inherits the buffer, the fit variants,
the step-size path and the persistence from :class:`trainers.strategies.reps.REPS`.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from dreps_gym import Gaussian, cluster_samples, update_policy
from dreps_gym.dreps import MAX_BACKTRACKS, split_nu_min
from dreps_gym.limits import MAX_HALVINGS, MAX_KL, MAX_POPULATION, MAX_RHO, TAU_RANGE
from dreps_gym.validation import (
    check_count,
    check_fraction,
    check_non_negative,
    check_positive,
    check_within,
)
from trainers.strategies.reps import REPS


class DREPS(REPS):
    """Dual REPS (``docs/theory.md``): repulsive low-reward clusters and attractive high-reward clusters.

    Extra parameters: ``xi`` (min KL to each low cluster), ``chi`` (max KL to each high cluster),
    ``nu_min`` (minimum total repulsion, in units of the batch's reward range), ``nu_split``
    ("paper" | "equal"), ``n_clusters`` (k-means clusters per clustering), ``n_low``/``n_high`` (caps on
    the repulsive/attractive clusters), ``selection`` ("two-means" | "fixed"), ``rho`` (eq. 4 weight,
    None: 10/D), ``tau`` (low-reward transform offset), ``max_backtracks`` (KL-guard halvings),
    ``low_shrinkage`` (repulsors' covariance pulled toward the policy's; 1: means only, see
    :func:`dreps_gym.cluster_samples`), ``noise_margin`` (raise each cluster's ξ/χ by the KL its own
    sampling noise puts between it and the policy, D/(2 n_eff): :func:`dreps_gym.update_policy`; None:
    the variant's, on for the improved one).
    Defaults are the paper's 2-D DREPS (up to 4 repulsive clusters chosen by the 2-means, 1 attractive)
    with the improved fit (``variant="improved"``); ``variant="paper"`` is the paper's algorithm.

    With ``restarts`` (see :class:`REPS`), ``restart_memory`` (True: all, an int: the most recent that
    many, False/0: none) keeps each converged optimum as a repulsive Gaussian in every later update, on
    top of that update's own clusters: the next runs are pushed, within the same KL-bounded dual
    (KL(π ‖ g) ≥ ξ, ν ≥ ν_min), away from the basins already found. See :meth:`memory_repulsors` for
    its covariance (``memory_scale``) and its floor (``memory_nu_min``). Off by default: measured, it
    did not beat restarts without memory (see ``docs/algorithm.md``).
    """

    name = "dreps"
    defaults: ClassVar[dict[str, Any]] = {
        **REPS.defaults,
        "xi": 5.0,
        "chi": None,
        "nu_min": 0.002,
        "nu_split": "paper",
        "n_clusters": 6,
        "n_low": 4,
        "n_high": 1,
        "selection": "two-means",
        "rho": None,
        "tau": 0.1,
        "max_backtracks": MAX_BACKTRACKS,
        "low_shrinkage": 1.0,
        "noise_margin": None,
        "variant": "improved",
        "restart_memory": False,
        "memory_scale": 0.5,
        "memory_nu_min": None,
    }

    def _validate(self, params: dict[str, Any]) -> dict[str, Any]:
        params = super()._validate(params)
        params["xi"] = check_within(params["xi"], "xi", 0.0, MAX_KL)
        chi = min(2.0 * params["epsilon"], MAX_KL) if params["chi"] is None else params["chi"]
        params["chi"] = check_within(chi, "chi", 0.0, MAX_KL)
        if np.ndim(params["nu_min"]) != 0:
            raise ValueError(
                "nu_min must be one number on a strategy (its clusters change every update, so per-cluster"
                f" values cannot be given), got {params['nu_min']!r}"
            )
        params["nu_min"] = check_non_negative(params["nu_min"], "nu_min")
        for key in ("n_low", "n_high"):
            params[key] = check_count(params[key], key, 0, MAX_POPULATION)
        params["max_backtracks"] = check_count(params["max_backtracks"], "max_backtracks", 0, MAX_HALVINGS)
        params["n_clusters"] = check_count(params["n_clusters"], "n_clusters", 1, MAX_POPULATION)
        if params["rho"] is not None:
            params["rho"] = check_positive(params["rho"], "rho", MAX_RHO)
        params["tau"] = check_within(params["tau"], "tau", *TAU_RANGE)
        if params["selection"] not in ("two-means", "fixed"):
            raise ValueError(f"selection must be 'two-means' or 'fixed', got {params['selection']!r}")
        if params["low_shrinkage"] is not None:
            params["low_shrinkage"] = check_fraction(params["low_shrinkage"], "low_shrinkage")
        if params["noise_margin"] is not None and not isinstance(params["noise_margin"], bool):
            raise ValueError(f"noise_margin must be True, False or None, got {params['noise_margin']!r}")
        if params["nu_split"] not in ("paper", "equal"):
            raise ValueError(f"nu_split must be 'paper' or 'equal', got {params['nu_split']!r}")
        if not isinstance(params["restart_memory"], bool):
            params["restart_memory"] = check_count(params["restart_memory"], "restart_memory")
        params["memory_scale"] = check_positive(params["memory_scale"], "memory_scale")
        if params["memory_nu_min"] is not None:
            params["memory_nu_min"] = check_non_negative(params["memory_nu_min"], "memory_nu_min")
        return params

    def memory_repulsors(self) -> list[Gaussian]:
        """The converged optima kept as repulsors: ``N(μ*, memory_scale² · Σ₀)``, Σ₀ the initial cov.

        Why not the converged policy's own covariance: it is ≤ 1e-3 of the initial std, so KL(π ‖ g)
        is huge for any π of a new run (the constraint KL ≥ ξ is trivially true) and its whitened
        precision (~1e6) makes the normalisability margin (:func:`dreps_gym.dreps.curvature_row`) cap ν
        at ~0: such a repulsor does nothing. A multiple of Σ₀ is what a restarted π = N(μ₀, Σ₀) can
        feel: at scale 1 its whitened precision is I (ν ≤ η allowed) and KL(π ‖ g) = ½|μ₀ − μ*|²/σ₀²
        binds near it; at 0.5 the precision is 4I (ν ≤ ~0.03 η at the restart, more as π narrows).
        Measured (BBOB f15–f24, D = 2 and 5, 15 instances; rastrigin/schwefel 2-D, 40 seeds; see
        docs/algorithm.md) 0.5 beat 0.25, 1 and 2 at the 0.1 % target, hence the
        default, but no scale beat restarts *without* memory: ``restart_memory`` is off by default.

        Their floor: the memory repulsors share ``memory_nu_min`` (None: ``nu_min``) equally among
        themselves, on top of the update's own clusters' ``nu_min`` (they carry no batch mean reward for
        the paper's 1/sqrt|R̄| split). With ``memory_nu_min=0`` only KL(π ‖ g) ≥ ξ acts.
        """
        keep = self.params["restart_memory"]
        optima = self._run.optima if self._run is not None else []
        count = len(optima) if keep is True else int(keep)
        if not count:
            return []
        shape = self._initial.scaled(self.params["memory_scale"] ** 2)
        return [shape.moved(g.mean) for g, _ in optima[-count:]]

    def _update(
        self, thetas: np.ndarray, rewards: np.ndarray, log_sampling: np.ndarray, log_policy: np.ndarray
    ) -> tuple[Gaussian, dict[str, Any]]:
        p = self.params
        low, high = cluster_samples(
            thetas,
            rewards,
            self.policy,
            p["n_clusters"],
            p["n_low"],
            p["n_high"],
            p["rho"],
            p["tau"],
            p["selection"],
            p["low_shrinkage"],
        )
        memory = self.memory_repulsors() if p["restarts"] else []
        nu_min: float | np.ndarray = p["nu_min"]
        if memory:
            floor = split_nu_min(p["nu_min"], low, p["nu_split"])
            total = p["nu_min"] if p["memory_nu_min"] is None else p["memory_nu_min"]
            nu_min = np.concatenate([floor, np.full(len(memory), total / len(memory))])
        new_policy, info = update_policy(
            thetas,
            rewards,
            self.policy,
            low=[*low, *memory],
            high=high,
            epsilon=p["epsilon"],
            xi=p["xi"],
            chi=p["chi"],
            nu_min=nu_min,
            log_sampling=log_sampling,
            nu_split=p["nu_split"],
            kl_tolerance=p["kl_tolerance"],
            max_backtracks=p["max_backtracks"],
            fit_rule=self.fit_rule,
            noise_margin=self._setting("noise_margin"),
            log_policy=log_policy,
        )
        info["clusters_low"] = [(g.mean, g.cov) for g in low]
        info["clusters_high"] = [(g.mean, g.cov) for g in high]
        if p["restarts"]:
            info["clusters_memory"] = [(g.mean, g.cov) for g in memory]
        return new_policy, info


class NDREPS(DREPS):
    """nDREPS: DREPS with repulsive clusters only (the paper's 2-D variant: up to three, no attractor)."""

    name = "ndreps"
    defaults: ClassVar[dict[str, Any]] = {**DREPS.defaults, "n_low": 3, "n_high": 0, "nu_min": 0.005}
