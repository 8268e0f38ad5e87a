"""The arenas: pure simulation, observations and controls, with Gymnasium and
PettingZoo faces. Importing this package registers ``playground/<Arena>-v0``."""

from gymnasium.envs.registration import register
from gymnasium.envs.registration import registry as gym_registry  # (envs.registry, the module, takes the name)

from envs.registry import ARENAS, gym_id

GYM_IDS = {name: gym_id(name) for name in ARENAS}  # tank -> playground/Tank-v0, tank-stationary -> .../TankStationary-v0

for _arena, _env_id in GYM_IDS.items():
    if _env_id not in gym_registry:
        # the single-seat env embeds an opponent policy, so it lives in agents/
        register(id=_env_id, entry_point="agents.gym_env:SingleSeatEnv", kwargs={"arena": _arena})
