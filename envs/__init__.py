"""Gymnasium MuJoCo environments of the GAE paper (§6.2): registered on import.

``GaeHumanoid-v0``
    3D biped, 33 state dimensions (qpos 17 + qvel 16), 10 actuated hinges (:class:`gae_envs.humanoid.GaeHumanoidEnv`).
``GaeTARS-v0``
    TARS-like robot of four blocks on one axle, 21 state dimensions (qpos 11 + qvel 10), 4 actuated hinges
    (:class:`gae_envs.tars.GaeTARSEnv`).

Both episodes are truncated after 1000 steps of 0.01 s; ``gym.make(..., max_episode_steps=N)`` changes the cap.
This package depends on gymnasium, mujoco, numpy and numba (the compiled loops around ``mujoco.rollout``), never on SB3
or torch.
"""

from gymnasium.envs.registration import register, registry

__all__ = ["ENV_IDS", "MAX_EPISODE_STEPS"]

#: episode cap of both tasks: 1000 control steps of 0.01 s = 10 s
MAX_EPISODE_STEPS = 1000

ENV_IDS = ("GaeHumanoid-v0", "GaeTARS-v0")

_ENTRY_POINTS = {
    "GaeHumanoid-v0": "gae_envs.humanoid:GaeHumanoidEnv",
    "GaeTARS-v0": "gae_envs.tars:GaeTARSEnv",
}
#: ``gymnasium.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")``: N worlds per mujoco.rollout call
_VECTOR_ENTRY_POINTS = {
    "GaeHumanoid-v0": "gae_envs.vector:GaeHumanoidVectorEnv",
    "GaeTARS-v0": "gae_envs.vector:GaeTARSVectorEnv",
}

for _env_id, _entry_point in _ENTRY_POINTS.items():
    if _env_id not in registry:
        register(
            id=_env_id,
            entry_point=_entry_point,
            vector_entry_point=_VECTOR_ENTRY_POINTS[_env_id],
            max_episode_steps=MAX_EPISODE_STEPS,
        )
