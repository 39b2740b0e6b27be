"""Demonstrations from the closed-loop expert, and their export as a Minari dataset.

:func:`collect_demonstrations` drives episodes with a labeller (the closed-loop exact expert by
default) and records ``(observation, action)`` pairs. Episodes start at the route start or, with
``random_starts``, at a random state set through the environment's reset options: a random
interval ``k``, a speed and time used drawn around the expert's own trajectory at that node,
and a previous force drawn around the expert's force — states the expert must recover from,
which is what a clone needs to learn. With a random-route config each episode draws a new
route. Start states from which the deadline cannot be met any more are skipped.

:func:`export_minari` writes episodes as a Minari dataset (optional extra ``[datasets]``; no hub
access; ``MINARI_DATASETS_PATH`` decides where, as Minari itself does).
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agents.drivers import Driver, current_route
from agents.envs import EnvConfig
from agents.features import ObservationFeatures
from agents.wrappers import base_action
from limetime_env.cliutil import UsageError, atomic_path
from limetime_env.route import Route


@dataclass(frozen=True)
class Demonstrations:
    """State–action pairs.

    Attributes:
        observations: ``(M, obs_dim)`` float32.
        actions: ``(M, act_dim)`` float32, the labeller's actions.
        episode: ``(M,)`` int, the episode each pair belongs to.
        base: ``(M,)`` float, the action that would re-apply the previous force at that state
            (NaN at a trip start), for incremental policies (:mod:`agents.wrappers`).
    """

    observations: np.ndarray
    actions: np.ndarray
    episode: np.ndarray
    base: np.ndarray

    def __len__(self) -> int:
        return len(self.actions)

    @property
    def n_episodes(self) -> int:
        """Number of distinct episodes."""
        return len(np.unique(self.episode))

    def __add__(self, other: Demonstrations) -> Demonstrations:
        if len(self) == 0:
            return other
        offset = int(self.episode.max()) + 1
        return Demonstrations(
            np.concatenate([self.observations, other.observations]),
            np.concatenate([self.actions, other.actions]),
            np.concatenate([self.episode, other.episode + offset]),
            np.concatenate([self.base, other.base]),
        )

    @classmethod
    def empty(cls, obs_dim: int, act_dim: int = 1) -> Demonstrations:
        """No pairs."""
        return cls(
            np.zeros((0, obs_dim), np.float32),
            np.zeros((0, act_dim), np.float32),
            np.zeros(0, int),
            np.zeros(0),
        )

    def save(self, path: str | Path) -> Path:
        """Write an ``.npz`` file at exactly ``path``, atomically (a temporary name in the
        same folder, renamed when complete); returns ``path``."""
        with atomic_path(path) as tmp, tmp.open("wb") as fh:
            np.savez_compressed(
                fh,
                observations=self.observations,
                actions=self.actions,
                episode=self.episode,
                base=self.base,
            )
        return Path(path)

    @classmethod
    def load(cls, path: str | Path) -> Demonstrations:
        """Read an ``.npz`` file written by :meth:`save`."""
        with np.load(path) as data:
            return cls(data["observations"], data["actions"], data["episode"], data["base"])


StartSampler = Callable[[np.random.Generator, Route, Any], dict[str, Any] | None]
"""``(rng, route, env) -> reset options`` (or ``None`` for the route start)."""


def random_start(
    rng: np.random.Generator,
    route: Route,
    reference: Any,
    spread: float = 0.25,
) -> dict[str, Any]:
    """Reset options for a random state near a reference trajectory.

    Args:
        rng: Generator.
        route: The route.
        reference: An :class:`agents.evaluate.EpisodeResult` of the expert on ``route`` (its
            speeds, forces and times at the nodes), or ``None`` for states drawn from the
            route's limits and schedule alone.
        spread: Relative spread of speed, time and force around the reference.
    """
    n = route.n
    k = int(rng.integers(0, n))
    limits = np.minimum(route.speed_limits, np.inf)
    if reference is not None and len(reference.speeds_mps) == n + 1:
        v_ref = reference.speeds_mps[k]
        t_ref = reference.times_s[k]
        u_ref = reference.forces_N[k - 1] if k > 0 else 0.0
    else:
        v_ref = route.length / route.trip_time
        t_ref = None
        u_ref = 0.0
    if k == 0:
        v = route.v_start
    else:
        v = float(np.clip(v_ref * (1.0 + spread * rng.uniform(-1, 1)), 0.5, limits[k - 1]))
        v = min(v, float(limits[k]))
    if t_ref is None:
        t_ref = route.trip_time * float(route.positions[k]) / route.length
    t = max(0.0, float(t_ref) * (1.0 + 0.5 * spread * rng.uniform(-1, 1))) if k > 0 else 0.0
    u = float(u_ref) * (1.0 + spread * rng.uniform(-1, 1)) if k > 0 else 0.0
    return {"interval": k, "speed": v, "time_used": t, "previous_force": u}


def collect_demonstrations(
    labeller: Driver,
    config: EnvConfig,
    n_episodes: int,
    seed: int = 0,
    start_options: Callable[[np.random.Generator, Route], dict[str, Any] | None] | None = None,
    actor: Driver | None = None,
    action_noise: float = 0.0,
    start_states: Sequence[dict[str, Any]] | None = None,
    max_seconds: float | None = None,
    features: ObservationFeatures | None = None,
) -> Demonstrations:
    """Episodes labelled by ``labeller``.

    Args:
        labeller: Gives the action recorded at each visited state (the expert).
        config: Environment config (fixed or random route).
        n_episodes: Number of episodes (ignored with ``start_states``).
        seed: Seed of the environment's first reset and of the start-state and noise draws.
        start_options: ``(rng, route) -> reset options`` for random starts, or ``None``.
        actor: Who drives (``None``: the labeller itself; DAgger passes the learner).
        action_noise: Standard deviation of Gaussian noise added to the actor's action (to
            visit more states).
        start_states: Reset options (with ``route``) to start one episode from each, e.g.
            states the learner visited (:func:`learner_states`).
        max_seconds: Stop starting new episodes after this wall time.
        features: Extra observation entries to record (:mod:`agents.features`), for policies
            that use them.
    """
    env = config.make(seed=seed)
    rng = np.random.default_rng(seed)
    obs_list: list[np.ndarray] = []
    act_list: list[np.ndarray] = []
    ep_list: list[int] = []
    base_list: list[float] = []
    failures: list[str] = []
    began = time.perf_counter()
    count = len(start_states) if start_states is not None else n_episodes
    for ep in range(count):
        if max_seconds is not None and time.perf_counter() - began > max_seconds:
            break
        try:
            if start_states is not None:
                obs, info = env.reset(options=dict(start_states[ep]))
            else:
                obs, info = env.reset()
                options = None if start_options is None else start_options(rng, current_route(env))
                if options is not None:
                    obs, info = env.reset(options={**options, "route": current_route(env)})
        except ValueError:
            continue  # a start state the environment rejects (e.g. above the limit)
        labeller.reset(env)
        if actor is not None:
            actor.reset(env)
        done = False
        while not done:
            try:
                label = np.asarray(labeller.act(obs, info), np.float32).reshape(-1)
            except Exception as err:  # no plan from here (or a solver failure): skip the rest
                failures.append(f"episode {ep}, interval {info.get('interval')}: {err}")
                break
            obs_list.append(
                features.augment(obs, env, info) if features else np.asarray(obs, np.float32)
            )
            act_list.append(label)
            ep_list.append(ep)
            base = base_action(env, info)
            base_list.append(np.nan if base is None else base)
            action: np.ndarray = (
                label if actor is None else np.asarray(actor.act(obs, info), np.float32)
            )
            if action_noise > 0.0:
                action = action + rng.normal(0.0, action_noise, size=action.shape)
            action = np.clip(action, -1.0, 1.0).astype(np.float32)
            obs, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
    env.close()
    if failures:
        warnings.warn(
            f"the labeller failed in {len(failures)} episode(s), which were cut there; first: "
            f"{failures[0]}",
            stacklevel=2,
        )
    if not act_list:
        shape = env.observation_space.shape
        assert shape is not None, "the environment's observation space is a Box"
        dim = int(np.prod(shape)) + (features.dim if features else 0)
        return Demonstrations.empty(dim)
    return Demonstrations(
        np.stack(obs_list), np.stack(act_list), np.asarray(ep_list), np.asarray(base_list)
    )


def learner_states(
    actor: Driver,
    config: EnvConfig,
    n_episodes: int,
    per_episode: int | None,
    seed: int = 0,
    action_noise: float = 0.0,
) -> list[dict[str, Any]]:
    """States a driver visits, as reset options (route included) to restart from them.

    Args:
        actor: The driver (the learner).
        config: Environment config.
        n_episodes: Episodes to drive.
        per_episode: States kept per episode, drawn at random (``None``: all).
        seed: Seed of the resets, the noise and the draw.
        action_noise: Gaussian noise on the actor's action.
    """
    env = config.make(seed=seed)
    rng = np.random.default_rng(seed)
    states: list[dict[str, Any]] = []
    for _ in range(n_episodes):
        obs, info = env.reset()
        route = current_route(env)
        actor.reset(env)
        visited = []
        done = False
        while not done:
            k = int(info["interval"])
            u_prev = None if k == 0 and float(info["t"]) == 0.0 else float(info["u"])
            visited.append(
                {
                    "route": route,
                    "interval": k,
                    "speed": float(info["v"]),
                    "time_used": float(info["t"]),
                    "previous_force": u_prev,
                }
            )
            action: np.ndarray = np.asarray(actor.act(obs, info), np.float32)
            if action_noise > 0.0:
                action = action + rng.normal(0.0, action_noise, size=action.shape)
            obs, _, terminated, truncated, info = env.step(np.clip(action, -1.0, 1.0))
            done = terminated or truncated
        if per_episode is not None and per_episode < len(visited):
            picks = rng.choice(len(visited), size=per_episode, replace=False)
            visited = [visited[i] for i in sorted(picks)]
        states += visited
    env.close()
    return states


def minari_available() -> bool:
    """Whether the optional ``minari`` package is installed."""
    import importlib.util

    return importlib.util.find_spec("minari") is not None


def check_minari_target(dataset_id: str, overwrite: bool = False) -> Path:
    """Check, before any work, that ``minari`` is installed and that the dataset
    ``dataset_id`` does not exist yet (unless ``overwrite``); returns its folder.

    Raises:
        UsageError: Minari missing, or the dataset exists.
    """
    if not minari_available():
        raise UsageError(
            f"--minari {dataset_id}: minari is not installed; pip install 'limetime[datasets]'"
        )
    from minari.storage import get_dataset_path

    path = Path(get_dataset_path(dataset_id))
    if path.exists() and not overwrite:
        raise UsageError(
            f"--minari {dataset_id}: the dataset exists at {path}; pass --overwrite to replace "
            "it or choose another id"
        )
    return path


def export_minari(
    labeller: Driver,
    dataset_id: str,
    n_episodes: int,
    route: str = "thesis-1",
    vehicle: str = "thesis",
    efficiency_map: str | None = "thesis-table9",
    seed: int = 0,
    overwrite: bool = False,
) -> Path:
    """Record ``n_episodes`` expert episodes as the Minari dataset ``dataset_id``.

    The environment is made with names (``gym.make("LiMETIME-v0", route="thesis-1", ...)``)
    so the dataset's environment spec is serialisable and recreatable. Infos are recorded with
    the same keys at reset and at every step: the exact state :data:`MINARI_INFO_KEYS`.
    Episodes are written as Minari ``EpisodeBuffer`` s directly (``minari[create]``'s jax is
    not needed).

    An existing dataset of that id is replaced only with ``overwrite`` (after the episodes
    are recorded).

    Returns:
        The dataset's folder (under ``MINARI_DATASETS_PATH`` when set).

    Raises:
        ModuleNotFoundError: ``minari`` is not installed (``pip install limetime[datasets]``).
        UsageError: The dataset exists and ``overwrite`` is false.
    """
    if not minari_available():
        raise ModuleNotFoundError(
            "minari is not installed: pip install 'limetime[datasets]' to export datasets"
        )
    import gymnasium as gym
    import minari
    from minari.data_collector import EpisodeBuffer

    import limetime_env.envs  # noqa: F401

    exists = check_minari_target(dataset_id, overwrite).exists()
    env = gym.make("LiMETIME-v0", route=route, vehicle=vehicle, efficiency_map=efficiency_map)
    buffers = []
    for ep in range(n_episodes):
        obs, info = env.reset(seed=seed + ep)
        labeller.reset(env)
        observations, infos = [obs], [_state_info(info)]
        actions, rewards, terminations, truncations = [], [], [], []
        done = False
        while not done:
            action = np.asarray(labeller.act(obs, info), np.float32).reshape(-1)
            obs, reward, terminated, truncated, info = env.step(action)
            done = terminated or truncated
            observations.append(obs)
            infos.append(_state_info(info))
            actions.append(action)
            rewards.append(float(reward))
            terminations.append(bool(terminated))
            truncations.append(bool(truncated))
        buffers.append(
            EpisodeBuffer(
                id=ep,
                seed=seed + ep,
                observations=np.stack(observations),
                actions=np.stack(actions),
                rewards=rewards,
                terminations=terminations,
                truncations=truncations,
                infos={k: np.array([i[k] for i in infos]) for k in MINARI_INFO_KEYS},
            )
        )
    if exists:
        minari.delete_dataset(dataset_id)
    with warnings.catch_warnings():  # no code permalink or e-mail to give
        warnings.filterwarnings("ignore", message=".*(code_permalink|author_email).*")
        _create(
            minari, dataset_id, buffers, env, labeller, route, vehicle, efficiency_map, n_episodes
        )
    env.close()
    return Path(minari.storage.get_dataset_path(dataset_id))


def _create(
    minari: Any,
    dataset_id: str,
    buffers: list[Any],
    env: Any,
    labeller: Driver,
    route: str,
    vehicle: str,
    efficiency_map: str | None,
    n_episodes: int,
) -> None:
    minari.create_dataset_from_buffers(
        dataset_id=dataset_id,
        buffer=buffers,
        env=env,
        eval_env=env.spec,
        author="LiMETIME (agents.demonstrations)",
        algorithm_name=getattr(labeller, "name", "expert"),
        description=(
            f"LiMETIME-v0 on {route} (vehicle {vehicle}, map {efficiency_map}): {n_episodes} "
            f"episodes driven by {getattr(labeller, 'name', 'the expert')}; infos hold the "
            f"exact state {', '.join(MINARI_INFO_KEYS)}."
        ),
    )


MINARI_INFO_KEYS = ("interval", "position", "E", "v", "t", "u", "battery_energy", "wheel_energy")
"""The exact state recorded with every Minari step: keys the environment reports both at
reset and at every step, as float64 (Minari needs the same info structure throughout)."""


def _state_info(info: dict[str, Any]) -> dict[str, Any]:
    return {key: np.float64(info[key]) for key in MINARI_INFO_KEYS}
