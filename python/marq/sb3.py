"""stable-baselines3 on marq: `MarqSB3VecEnv` is SB3's VecEnv interface over the Rust vector env
(N envs stepped in parallel, reset in the same step with `terminal_observation` and
`TimeLimit.truncated` in the infos, as SB3's own VecEnvs give them), and `make_vec_env` wraps it in
`VecMonitor` so SB3 logs rollout/ep_rew_mean. Needs `pip install stable-baselines3`.

    from stable_baselines3 import PPO
    from marq.sb3 import make_vec_env
    model = PPO("MlpPolicy", make_vec_env("dist-err", n_envs=8, seed=0), n_steps=256).learn(100_000)
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

try:
    from stable_baselines3.common.vec_env import VecEnv, VecMonitor
except ImportError as e:  # the optional dependency, named with what installs it
    raise ImportError('marq.sb3 needs stable-baselines3: pip install "marq[sb3]"') from e

from . import _marq
from .env import _spaces, run_settings


class MarqSB3VecEnv(VecEnv):
    def __init__(self, agent: str | None = None, n_envs: int = 8, profile: str | None = None, *,
                 config=None, preference: float | None = None, **settings):
        self.run = run_settings(agent, profile, config, **settings)
        self._v = _marq.VecEnv(json.dumps(self.run), int(n_envs), preference, "same-step")
        obs, act, _ = _spaces(self._v.obs_dim)
        self.render_mode = None  # marq envs do not render
        super().__init__(int(n_envs), obs, act)
        self._seeds: list[int] | None = None
        self._actions = None

    def seed(self, seed: int | None = None):
        if seed is None:
            seed = int(np.random.SeedSequence().generate_state(1)[0])
        self._seeds = [seed + i for i in range(self.num_envs)]
        return self._seeds

    def reset(self):
        if self._seeds is None and not hasattr(self, "_started"):
            self.seed()
        obs, _ = self._v.reset(self._seeds)
        self._seeds, self._started = None, True
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.ascontiguousarray(actions, dtype=np.float32).reshape(self.num_envs, 4)

    def step_wait(self):
        obs, rewards, terminated, truncated, objectives, final, facts, _ = self._v.step(self._actions)
        dones = terminated | truncated
        infos: list[dict[str, Any]] = [{"objectives": objectives[i]} for i in range(self.num_envs)]
        for i in np.flatnonzero(dones):
            infos[i]["terminal_observation"] = final[i]
            infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            # SB3 logs rollout/success_rate from this key at each episode's end.
            infos[i]["is_success"] = bool(facts["is_success"][i])
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        pass

    def get_attr(self, attr_name, indices=None):
        return [getattr(self, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name, value, indices=None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name, *args, indices=None, **kwargs):
        raise AttributeError(f"marq's vector env steps its envs in Rust: no per-env {method_name}()")

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False for _ in self._get_indices(indices)]


def make_vec_env(agent: str = "dist-err", n_envs: int = 8, seed: int | None = None, **kwargs) -> VecMonitor:
    """`n_envs` marq envs as an SB3 VecEnv with episode statistics (VecMonitor)."""
    venv = MarqSB3VecEnv(agent, n_envs, **kwargs)
    venv.seed(seed)
    return VecMonitor(venv)
