"""Behaviour cloning, DAgger and ensembles of SB3 policies, in plain torch.

(The ``imitation`` library cannot be installed beside gymnasium 1.x, so these are written
here; they are small on purpose.)

* :func:`behaviour_cloning` fits an SB3 policy's deterministic action to the expert's by mean
  squared error of the applied action (:func:`applied_mse`; ``loss="mse"``, any SB3
  algorithm: PPO/A2C means, SAC/TQC/TD3/DDPG actors) or maximises the log-likelihood of the
  expert's action under the policy's Gaussian (``loss="nll"``, PPO/A2C: also fits the action
  spread).
* :func:`dagger` (Ross, Gordon & Bagnell, 2011): clone the expert's demonstrations, then
  repeatedly let the *learner* drive (with a little action noise), have the closed-loop expert
  label every state it visits, aggregate, and re-fit.
* :func:`fit_ensemble`: fresh networks fit on a clone's aggregated labels, their actions
  averaged at evaluation (:class:`agents.drivers.EnsembleModel`).

The cloned model is an ordinary SB3 model of the chosen algorithm, saved as a run folder
(``model.zip`` + ``args.json``; ``config.yml`` records the supervision of its driver), so
``limetime evaluate --model DIR`` scores it and ``limetime train --init-from DIR`` fine-tunes it
with PPO or SAC.
"""

from __future__ import annotations

import json
import time
import warnings
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml

from agents.callbacks import save_model
from agents.demonstrations import Demonstrations, collect_demonstrations, learner_states
from agents.drivers import (
    MEMBERS_DIR,
    Driver,
    SB3Driver,
    config_supervision,
    run_config,
    with_supervision,
)
from agents.envs import EnvConfig
from agents.features import FeatureWrapper, ObservationFeatures
from agents.hyperparams import ALGOS, ENV_ID, algo_kwargs, load_hyperparams
from agents.train import TrainArgs, clear_run
from agents.wrappers import ActionMap
from limetime_env.cliutil import atomic_write_text, output_dir
from limetime_env.supervision import SupervisionConfig


@dataclass(frozen=True)
class BCConfig:
    """Supervised fit settings.

    Attributes:
        epochs: Passes over the data.
        batch_size: Minibatch size.
        learning_rate: Adam step size at the start (cosine decay to 1 % of it).
        loss: ``mse`` on the deterministic action, or ``nll`` (Gaussian policies only).
        seed: Torch seed of the minibatch order.
    """

    epochs: int = 1000
    batch_size: int = 64
    learning_rate: float = 1e-3
    loss: str = "mse"
    seed: int = 0


def new_model(
    algo: str, config: EnvConfig, hyperparams: dict[str, Any] | None = None, seed: int = 0
) -> Any:
    """An untrained SB3 model of ``algo`` with the run hyperparameters, on one environment."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    params = load_hyperparams(algo, ENV_ID, hyperparams)
    features = ObservationFeatures.from_params(params)
    if features:
        env = DummyVecEnv([lambda: FeatureWrapper(config.make(), features)])
    else:
        env = DummyVecEnv([config.make])
    shape = env.action_space.shape
    assert shape is not None, "the environment's action space is a Box"
    kwargs = algo_kwargs(algo, params, n_actions=int(shape[0]))
    with warnings.catch_warnings():  # rollout sizes are for training, not for cloning
        warnings.filterwarnings("ignore", message=".*mini-batch size.*")
        return ALGOS[algo](params.get("policy", "MlpPolicy"), env, seed=seed, verbose=0, **kwargs)


def policy_action(policy: Any, obs: torch.Tensor) -> torch.Tensor:
    """The deterministic action of an SB3 policy, differentiable, in action units."""
    return policy._predict(obs, deterministic=True)


def targets(demos: Demonstrations, mapping: ActionMap | None) -> np.ndarray:
    """The policy outputs that reproduce the demonstrated actions: the actions themselves, or
    for an incremental policy the outputs :meth:`ActionMap.delta` gives from each base."""
    if mapping is None:
        return demos.actions
    out = np.empty_like(demos.actions)
    for j, (a, b) in enumerate(zip(demos.actions[:, 0], demos.base, strict=True)):
        out[j, 0] = mapping.delta(None if np.isnan(b) else float(b), float(a))
    return out


def action_error(model: Any, demos: Demonstrations, mapping: ActionMap | None = None) -> float:
    """Root mean square difference [action units] between the action the model would apply
    (deterministic, clipped, through ``mapping``) and the demonstrated one."""
    obs = torch.as_tensor(demos.observations)
    with torch.no_grad():
        pred = policy_action(model.policy, obs).clamp(-1.0, 1.0).numpy().reshape(-1)
    if mapping is not None:
        pred = np.array(
            [
                mapping.absolute(None if np.isnan(b) else float(b), float(d))
                for d, b in zip(pred, demos.base, strict=True)
            ]
        )
    return float(np.sqrt(np.mean((pred - demos.actions[:, 0]) ** 2)))


def applied_mse(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean square error of the *applied* action: the environment clips actions to
    ``[-1, 1]``, so a target at a bound (full traction, full braking) is met by any output at
    or beyond it, and only outputs short of it are charged. (Plain MSE would pull such outputs
    back to the bound from both sides and leave half of them a little short: full traction
    read as 99 %, time lost on every tight timetable.) Targets inside the bounds: plain MSE.
    """
    err = pred - target
    err = torch.where(target >= 1.0 - BOUND_TOL, torch.clamp(err, max=0.0), err)
    err = torch.where(target <= -1.0 + BOUND_TOL, torch.clamp(err, min=0.0), err)
    return torch.mean(err**2)


BOUND_TOL = 1e-6
"""Targets within this of ±1 count as at the bound (:func:`applied_mse`)."""


def behaviour_cloning(
    model: Any,
    demos: Demonstrations,
    cfg: BCConfig | None = None,
    mapping: ActionMap | None = None,
) -> list[float]:
    """Fit ``model.policy`` to ``demos`` in place; returns the loss per epoch.

    Args:
        model: An SB3 model (its policy is trained).
        demos: The demonstrations.
        cfg: Fit settings.
        mapping: The run's incremental action map, if its policy outputs changes.

    Raises:
        ValueError: No demonstrations, or ``nll`` for a policy without a Gaussian.
    """
    cfg = cfg or BCConfig()
    if len(demos) == 0:
        raise ValueError("behaviour cloning needs at least one demonstration, got none")
    if cfg.loss not in ("mse", "nll"):
        raise ValueError(f"loss {cfg.loss!r} is not 'mse' or 'nll'")
    policy = model.policy
    if cfg.loss == "nll" and not hasattr(policy, "get_distribution"):
        raise ValueError(f"loss 'nll' needs a Gaussian policy; {type(model).__name__} has none")
    params = (
        list(policy.actor.parameters()) if hasattr(policy, "actor") else list(policy.parameters())
    )
    optimiser = torch.optim.Adam(params, lr=cfg.learning_rate)
    n_batches = -(-len(demos) // cfg.batch_size)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(
        optimiser, T_max=cfg.epochs * n_batches, eta_min=cfg.learning_rate * 1e-2
    )
    obs = torch.as_tensor(demos.observations)
    act = torch.as_tensor(targets(demos, mapping))
    gen = torch.Generator().manual_seed(cfg.seed)
    policy.set_training_mode(True)
    losses = []
    for _ in range(cfg.epochs):
        order = torch.randperm(len(obs), generator=gen)
        total = 0.0
        for start in range(0, len(obs), cfg.batch_size):
            idx = order[start : start + cfg.batch_size]
            if cfg.loss == "mse":
                pred = policy_action(policy, obs[idx]).reshape(act[idx].shape)
                loss = applied_mse(pred, act[idx])
            else:
                dist = policy.get_distribution(obs[idx])
                loss = -dist.log_prob(act[idx]).mean()
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            schedule.step()
            total += float(loss.detach()) * len(idx)
        losses.append(total / len(obs))
    policy.set_training_mode(False)
    return losses


@dataclass(frozen=True)
class DaggerConfig:
    """DAgger settings.

    Attributes:
        iterations: Rounds of (learner drives → expert labels → aggregate → re-fit).
        episodes_per_iteration: Learner episodes per round.
        action_noise: Gaussian noise on the learner's action while collecting.
        random_starts: Whether learner episodes also start from random states
            (``closed_loop`` labelling).
        labelling: ``closed_loop`` — the labeller labels every state the learner visits
            (classic DAgger); ``tail`` — at ``states_per_episode`` states the learner visited,
            the labeller drives from that state to the end and every state of its
            continuation is labelled (one solve per state with
            :class:`agents.drivers.PlanOnceExpert`: DAgger for an expensive expert).
        states_per_episode: Learner states restarted from per episode (``tail``).
        max_seconds_per_round: Wall-time cap of the labelling in a round.
        bc: Settings of each re-fit.
    """

    iterations: int = 5
    episodes_per_iteration: int = 10
    action_noise: float = 0.05
    random_starts: bool = True
    labelling: str = "closed_loop"
    states_per_episode: int | None = 5
    max_seconds_per_round: float | None = None
    bc: BCConfig = field(default_factory=BCConfig)


def dagger(
    model: Any,
    expert: Driver,
    config: EnvConfig,
    demos: Demonstrations,
    cfg: DaggerConfig | None = None,
    start_options: Any = None,
    seed: int = 0,
    log: Any = print,
    mapping: ActionMap | None = None,
    features: ObservationFeatures | None = None,
    supervision: SupervisionConfig | None = None,
    on_round: Callable[[Demonstrations, list[dict[str, Any]]], None] | None = None,
) -> tuple[Demonstrations, list[dict[str, Any]]]:
    """DAgger from initial demonstrations; ``model`` is trained in place.

    Args:
        model: The learner (an SB3 model).
        expert: The labeller (``tail`` labelling: a driver that drives from any state).
        config: Environment config.
        demos: Initial demonstrations.
        cfg: DAgger settings.
        start_options: Random start states for ``closed_loop`` labelling.
        seed: Seed of the rounds.
        log: Where progress lines go.
        mapping: The learner's incremental action map, if any.
        features: The learner's extra observation entries (:mod:`agents.features`).
        supervision: The supervision of the learner as it drives
            (:class:`agents.drivers.SB3Driver`; default: the three guards, no controller,
            no deadband).
        on_round: Called with the aggregated demonstrations and the history so far after
            every finished round (round 0, the first fit, included), e.g. to save them.

    Returns:
        The aggregated demonstrations and one history row per round (pairs, action error).
    """
    cfg = cfg or DaggerConfig()
    history = []
    behaviour_cloning(model, demos, cfg.bc, mapping)
    history.append(_row(0, model, demos, mapping))
    log(f"dagger round 0: {len(demos)} pairs, action RMSE {history[-1]['action_rmse']:.4f}")
    if on_round is not None:
        on_round(demos, history)
    for it in range(1, cfg.iterations + 1):
        learner = SB3Driver(
            model,
            incremental=mapping,
            features=features or ObservationFeatures(),
            supervision=supervision,
            name="learner",
        )
        if cfg.labelling == "tail":
            states = learner_states(
                learner,
                config,
                cfg.episodes_per_iteration,
                cfg.states_per_episode,
                seed=seed + 1000 * it,
                action_noise=cfg.action_noise,
            )
            new = collect_demonstrations(
                expert,
                config,
                0,
                seed + 1000 * it,
                start_states=states,
                max_seconds=cfg.max_seconds_per_round,
                features=features,
            )
        elif cfg.labelling == "closed_loop":
            new = collect_demonstrations(
                expert,
                config,
                cfg.episodes_per_iteration,
                seed=seed + 1000 * it,
                start_options=start_options if cfg.random_starts else None,
                actor=learner,
                action_noise=cfg.action_noise,
                max_seconds=cfg.max_seconds_per_round,
                features=features,
            )
        else:
            raise ValueError(f"labelling {cfg.labelling!r} is not 'closed_loop' or 'tail'")
        demos = demos + new
        behaviour_cloning(model, demos, cfg.bc, mapping)
        history.append(_row(it, model, demos, mapping))
        log(
            f"dagger round {it}: +{len(new)} pairs → {len(demos)}, "
            f"action RMSE {history[-1]['action_rmse']:.4f}"
        )
        if on_round is not None:
            on_round(demos, history)
    return demos, history


def _row(it: int, model: Any, demos: Demonstrations, mapping: ActionMap | None) -> dict[str, Any]:
    return {
        "round": it,
        "pairs": len(demos),
        "episodes": demos.n_episodes,
        "action_rmse": action_error(model, demos, mapping),
        "time": time.time(),
    }


def save_clone(
    model: Any,
    out: str | Path,
    algo: str,
    config: EnvConfig,
    method: str,
    details: dict[str, Any],
    hyperparams: dict[str, Any] | None = None,
    supervision: SupervisionConfig | None = None,
) -> Path:
    """Write a cloned model as a run folder (``model.zip``, ``args.json``, ``config.yml``,
    ``imitation.json``), each file atomically. The caller checks the folder first
    (``output_dir``).

    ``supervision`` is recorded in ``config.yml`` as the supervision of the clone's driver
    (:func:`agents.drivers.config_supervision` reads it back); ``None``: what the
    hyperparameters set (:meth:`~limetime_env.supervision.SupervisionConfig.from_hyperparams`).
    """
    run_dir = Path(out)
    run_dir.mkdir(parents=True, exist_ok=True)
    save_model(model, run_dir / "model.zip")
    args = {
        "algo": algo,
        "out": str(run_dir),
        "route": config.route,
        "vehicle": config.vehicle,
        "efficiency_map": config.efficiency_map,
        "hyperparams": dict(hyperparams or {}),
        "env_kwargs": dict(config.env_kwargs),
        "timesteps": 0,
    }
    atomic_write_text(run_dir / "args.json", json.dumps(args, indent=1))
    params = load_hyperparams(algo, ENV_ID, hyperparams)
    if supervision is None:
        supervision = SupervisionConfig.from_hyperparams(params)
    data = {
        "env_id": ENV_ID,
        "algo": algo,
        "hyperparams": params,
        "env": config.to_dict(),
        "method": method,
    }
    atomic_write_text(
        run_dir / "config.yml",
        yaml.safe_dump(with_supervision(data, supervision), sort_keys=False),
    )
    atomic_write_text(
        run_dir / "imitation.json",
        json.dumps({"method": method, **details}, indent=1, default=_jsonable),
    )
    return run_dir


def _jsonable(value: Any) -> Any:
    if hasattr(value, "__dataclass_fields__"):
        return asdict(value)
    if isinstance(value, np.generic):
        return value.item()
    return str(value)


def fit_ensemble(
    source: str | Path,
    out: str | Path,
    members: int = 3,
    epochs: int = 100,
    seed: int = 0,
    log: Any = print,
    overwrite: bool = False,
    supervision: SupervisionConfig | None = None,
) -> Path:
    """``members`` fresh networks fit on the aggregated demonstrations of the clone ``source``
    (a BC or DAgger run folder with ``demonstrations.npz``), written as one run folder whose
    driver averages their actions (:class:`agents.drivers.EnsembleModel`).

    Each member is a new model of the source's algorithm and hyperparameters, seeded
    ``seed + j``, fit for ``epochs`` by :func:`behaviour_cloning`. Averaging cancels much of
    the members' independent fit error, which a driver of unseen routes pays for twice: in
    energy and in the comfort term's force changes. ``model.zip`` is the first member (what
    ``limetime train --init-from`` fine-tunes); the others are ``members/<j>.zip``.

    ``out`` must be absent or empty unless ``overwrite`` (checked before any fit). The
    ensemble's driver has the supervision ``supervision`` (default: the source clone's,
    :func:`agents.drivers.config_supervision`), recorded in its ``config.yml``.

    Raises:
        ValueError: Fewer than 2 members or epochs < 1, ``source`` is not a clone with
            demonstrations, or ``out`` holds files (without ``overwrite``).
    """
    if int(members) < 2:
        raise ValueError(f"an ensemble needs at least 2 members, got members={members!r}")
    if int(epochs) < 1:
        raise ValueError(f"ensemble epochs must be at least 1, got {epochs!r}")
    source = Path(source)
    demo_file = source / "demonstrations.npz"
    if not demo_file.exists() or not (source / "args.json").exists():
        raise ValueError(
            f"{source} is not a clone run folder with demonstrations (needs args.json and "
            "demonstrations.npz, as `limetime imitate` writes)"
        )
    output_dir(out, option="--out", overwrite=overwrite)
    if supervision is None:
        supervision = config_supervision(run_config(source))
    run = TrainArgs.from_run(source)  # a clone's args.json is a run's (save_clone)
    config, hyperparams, algo = run.env_config, dict(run.hyperparams), run.algo
    params = load_hyperparams(algo, ENV_ID, hyperparams)
    mapping = ActionMap.of(params.get("incremental_action"))
    demos = Demonstrations.load(demo_file)
    start = time.perf_counter()
    models, errors = [], []
    for j in range(int(members)):
        torch.manual_seed(seed + j)
        model = new_model(algo, config, hyperparams, seed=seed + j)
        behaviour_cloning(model, demos, BCConfig(epochs=int(epochs), seed=seed + j), mapping)
        models.append(model)
        errors.append(action_error(model, demos, mapping))
        log(f"ensemble member {j + 1}/{members}: action RMSE {errors[-1]:.4f}")
    clear_run(out)  # an earlier run's files (with overwrite); the demonstrations are loaded
    for j, model in enumerate(models[1:], start=1):  # members first: args.json marks a run
        save_model(model, Path(out) / MEMBERS_DIR / f"{j}.zip")
    run_dir = save_clone(
        models[0],
        out,
        algo,
        config,
        method="ensemble",
        details={
            "source": str(source),
            "members": int(members),
            "epochs": int(epochs),
            "seed": int(seed),
            "pairs": len(demos),
            "action_rmse": errors,
            "wall_s": round(time.perf_counter() - start, 2),
        },
        hyperparams=hyperparams,
        supervision=supervision,
    )
    return run_dir
