"""Registration of ``LiMETIME-v0`` with Gymnasium.

:func:`register_envs` is called by ``limetime_env/__init__.py`` (so ``import limetime_env`` and
``gym.make("limetime_env:LiMETIME-v0")`` both work) and by ``limetime_env.envs``. It is
idempotent. The entry points are strings, so registering imports neither the environment nor
the vector environment.
"""

from __future__ import annotations

ENV_ID = "LiMETIME-v0"
"""Gymnasium id of the environment."""

ENTRY_POINT = "limetime_env.envs:LiMETIMEEnv"
"""Single-environment class."""

VECTOR_ENTRY_POINT = "limetime_env.envs.vector:LiMETIMEVectorEnv"
"""Native vector environment (numpy over N trains), for
``gym.make_vec(ENV_ID, num_envs, vectorization_mode="vector_entry_point")``."""


def register_envs() -> None:
    """Register ``LiMETIME-v0`` unless it is registered already."""
    from gymnasium.envs.registration import register, registry

    if ENV_ID in registry:
        return
    register(id=ENV_ID, entry_point=ENTRY_POINT, vector_entry_point=VECTOR_ENTRY_POINT)
