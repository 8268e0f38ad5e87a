"""The arenas: pure simulation, observations and controls, with Gymnasium and
PettingZoo faces. Importing this package registers ``playground/<Arena>-v0``."""

from gymnasium.envs.registration import register, registry

GYM_IDS = {
    "tank": "playground/Tank-v0",
    "sumo": "playground/Sumo-v0",
    "soccer": "playground/Soccer-v0",
    "shooter": "playground/Shooter-v0",
    "tank-stationary": "playground/TankStationary-v0",
    "soccer-sudden-death": "playground/SoccerSuddenDeath-v0",
}

for _arena, _env_id in GYM_IDS.items():
    if _env_id not in registry:
        # the single-seat env embeds an opponent policy, so it lives in agents/
        register(id=_env_id, entry_point="agents.gym_env:SingleSeatEnv", kwargs={"arena": _arena})
