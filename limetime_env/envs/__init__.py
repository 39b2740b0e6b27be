"""The Gymnasium environment ``LiMETIME-v0`` and its helpers.

Importing this package registers ``LiMETIME-v0``. The environment class and the route sampler
are loaded on first access, so ``import limetime_env`` stays light.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from limetime_env.envs.registration import ENV_ID, register_envs

if TYPE_CHECKING:
    from limetime_env.envs.limetime_env import LiMETIMEEnv
    from limetime_env.envs.rules import force_to_action
    from limetime_env.envs.sampler import RandomRouteSampler

__all__ = ["ENV_ID", "LiMETIMEEnv", "RandomRouteSampler", "force_to_action", "register_envs"]

_LAZY = {
    "LiMETIMEEnv": "limetime_env.envs.limetime_env",
    "RandomRouteSampler": "limetime_env.envs.sampler",
    "force_to_action": "limetime_env.envs.rules",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'limetime_env.envs' has no attribute {name!r}")


register_envs()
