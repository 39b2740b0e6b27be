"""Agent-side action parametrisation: :class:`IncrementalAction` (hold, or change by a step).

The comfort term ``λ Σ|Δu|`` (λ = 500 m) makes every kN of force change cost 0.5 MJ, so good
trips keep the force constant over long stretches (the exact expert's plans are piecewise
constant) and change it in a few deliberate steps. An agent that outputs an *absolute* action
pays for every bit of jitter of its network. Here the agent outputs a change instead:

    base  = the action that re-applies the previous interval's force at the current speed
    a     = clip(base + κ · shrink(δ, z), −1, 1),   shrink(δ, z) = sign(δ) max(|δ| − z, 0)/(1 − z)

``shrink`` is soft thresholding, the proximal map of an L1 penalty on the change: outputs with
``|δ| ≤ z`` hold the force *exactly*, larger ones change it continuously. Right after a reset
without a previous force (a trip start) the action is absolute, ``a = δ``. The wrapper only
re-parametrises the action: the environment, its reward and every reported number are
unchanged. It is enabled per algorithm in the hyperparameter files
(``incremental_action: {scale: κ, deadzone: z}``), recorded in the run folder, and applied at
evaluation by :class:`agents.drivers.SB3Driver` through the same functions. The supervision
layers that act on the resulting action are wrappers of :mod:`limetime_env.supervision`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from limetime_env.envs.rules import ForceEnvelope
from limetime_env.supervision import previous_action


@dataclass(frozen=True)
class ActionMap:
    """``δ ↦ a`` of the module docstring.

    Attributes:
        scale: κ, the largest change of the action per interval.
        deadzone: z, the output magnitude below which the force is held exactly.
    """

    scale: float = 0.5
    deadzone: float = 0.1

    def __post_init__(self) -> None:
        if not 0.0 < self.scale <= 2.0:
            raise ValueError(f"incremental_action scale must be in (0, 2], got {self.scale!r}")
        if not 0.0 <= self.deadzone < 1.0:
            raise ValueError(
                f"incremental_action deadzone must be in [0, 1), got {self.deadzone!r}"
            )

    @classmethod
    def of(cls, spec: Any) -> ActionMap | None:
        """From hyperparameter data: ``None``, a number (κ) or ``{scale, deadzone}``."""
        if spec is None or isinstance(spec, ActionMap):
            return spec
        if isinstance(spec, dict):
            return cls(**{k: float(v) for k, v in spec.items()})
        return cls(scale=float(spec))

    def absolute(self, base: float | None, delta: float) -> float:
        """The environment's action for output ``delta`` (``base is None``: absolute)."""
        d = float(np.clip(delta, -1.0, 1.0))
        if base is None:
            return d
        z = self.deadzone
        step = np.sign(d) * max(abs(d) - z, 0.0) / (1.0 - z)
        return float(np.clip(base + self.scale * step, -1.0, 1.0))

    def delta(self, base: float | None, action: float) -> float:
        """An output that gives ``action`` from ``base`` (the inverse, for cloning labels):
        0 for a hold, else the matching value outside the dead zone (clipped to ±1)."""
        if base is None:
            return float(np.clip(action, -1.0, 1.0))
        change = (float(action) - base) / self.scale
        if abs(change) < 1e-9:
            return 0.0
        z = self.deadzone
        return float(np.clip(np.sign(change) * (z + abs(change) * (1.0 - z)), -1.0, 1.0))


def base_action(env: Any, info: dict[str, Any]) -> float | None:
    """The action that re-applies the previous interval's force at the current speed, or
    ``None`` at a trip start without a previous force (node 0, t = 0, no force):
    :func:`limetime_env.supervision.previous_action` with ``env``'s vehicle."""
    return previous_action(ForceEnvelope.of(env.unwrapped.vehicle), info)


class IncrementalAction(gym.Wrapper):
    """The environment with the action of :class:`ActionMap` (module docstring).

    Args:
        env: The environment.
        scale: κ.
        deadzone: z.
    """

    def __init__(self, env: gym.Env, scale: float = 0.5, deadzone: float = 0.1) -> None:
        super().__init__(env)
        self.mapping = ActionMap(scale, deadzone)
        self._base: float | None = None

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._base = base_action(self.env, info)
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        delta = float(np.asarray(action, dtype=float).reshape(-1)[0])
        if not np.isfinite(delta):
            raise ValueError(f"action must be finite, got {action!r}")
        a = self.mapping.absolute(self._base, delta)
        obs, reward, terminated, truncated, info = self.env.step(np.array([a], np.float32))
        self._base = base_action(self.env, info)
        return obs, reward, terminated, truncated, info
