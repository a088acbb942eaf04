"""Gymnasium environments over marq's training env.

`MarqEnv` is one `learn::env::QuadEnv` and `MarqVectorEnv` N of them stepped in parallel in Rust
(Gymnasium's vector API, NEXT_STEP or SAME_STEP autoreset). An env is described by the same
settings as a training run (`policy train --config`): agent, profile, wind, reward weights, λ,
episode_steps, start, goal, the flight task, ideal_model, given as keyword arguments, a dict or a
run file (TOML/JSON, or a model directory's card.json), in that order of precedence.

Observations are float32 (12-d kinematic for baseline/dist, 15-d with the action errors for
dist-err/dist-err-u/lstm/dist-err-learned, 16-d with the preference w for ser, 20-d for the
flight profile); actions are [dx, dy, dz, speed] in [-1, 1] (clipped); `info["objectives"]` is the
vector reward [R_nav, R_err] (`vector_reward=True` returns it as the reward, as MO-Gymnasium's
envs do, with `reward_space`). Seeding: `reset(seed=s)` re-seeds the wind schedule's phase, the
flight task's draws and ser's preference draws; the vector env gives env i the seed s + i, so it
steps exactly as `gymnasium.vector.SyncVectorEnv` of the same envs.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _marq

_SEED_BOUND = 2**63


def run_settings(agent: str | None = None, profile: str | None = None, config=None, **settings) -> dict:
    """The run of an env or a training as a dict: `config` (a run file's path, or a dict) with
    `agent`, `profile` and `settings` on top (`lam` stands for `lambda`, a Python keyword).
    Relative paths are the file's for a file, the working directory's for arguments."""
    if "lam" in settings:
        settings["lambda"] = settings.pop("lam")
    if isinstance(config, (str, Path)):
        base = _marq.read_run_file(str(config))
    else:
        base = _marq.merge_run("{}", json.dumps(dict(config or {})))
    top = dict(settings)
    if agent is not None:
        top["agent"] = agent
    if profile is not None:
        top["profile"] = profile
    run = json.loads(_marq.merge_run(base, json.dumps(top)))
    run.setdefault("agent", "dist-err")
    return run


def resolve(run: dict) -> dict:
    """Every knob of `run`, resolved onto the agent's defaults (what a model card records)."""
    return json.loads(_marq.resolve(json.dumps(run)))


def _spaces(obs_dim: int):
    obs = spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32)
    act = spaces.Box(-1.0, 1.0, (4,), np.float32)
    rew = spaces.Box(-np.inf, np.inf, (2,), np.float32)
    return obs, act, rew


def _fresh_seed(rng: np.random.Generator) -> int:
    return int(rng.integers(_SEED_BOUND))


class MarqEnv(gym.Env):
    """One marq training env. `preference` fixes ser's w (otherwise drawn per episode, as in
    training); `vector_reward` returns [R_nav, R_err] as the reward."""

    metadata = {"render_modes": []}

    def __init__(self, agent: str | None = None, profile: str | None = None, *, config=None,
                 preference: float | None = None, vector_reward: bool = False,
                 render_mode: str | None = None, **settings):
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r}: marq envs do not render (fly a model in the SIL for that)")
        self.run = run_settings(agent, profile, config, **settings)
        self._env = _marq.Env(json.dumps(self.run), preference)
        self.observation_space, self.action_space, self.reward_space = _spaces(self._env.obs_dim)
        self.vector_reward = vector_reward
        self.obs_names = tuple(self._env.obs_names)
        self.action_s = self._env.action_s
        self._seeded = False

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if seed is None and not self._seeded:
            seed = _fresh_seed(self.np_random)
        self._seeded = True
        obs = self._env.reset(seed)
        return obs, {"preference": self._env.preference, "goal": np.array(self._env.goal)}

    def step(self, action):
        a = np.ascontiguousarray(action, dtype=np.float32).reshape(-1)
        obs, reward, terminated, truncated, objectives = self._env.step(a)
        objectives = np.array(objectives, dtype=np.float32)
        info = {"objectives": objectives}
        return obs, (objectives.copy() if self.vector_reward else float(reward)), terminated, truncated, info

    def set_preference(self, w: float) -> None:
        """Fix ser's w from the next episode on (an env made with preference=None draws its own)."""
        self._env.set_preference(float(w))

    @property
    def position(self) -> np.ndarray:
        """The vehicle's true position [m]."""
        return np.array(self._env.position)


class MarqVectorEnv(VectorEnv):
    """`num_envs` marq training envs stepped together in Rust on every core (Gymnasium's vector
    API). Infos: `objectives` (num_envs × 2, [R_nav, R_err]); with SAME_STEP autoreset,
    `final_obs` and `_final_obs` as SyncVectorEnv gives them."""

    def __init__(self, num_envs: int = 8, agent: str | None = None, profile: str | None = None, *,
                 config=None, preference: float | None = None,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
                 vector_reward: bool = False, render_mode: str | None = None, **settings):
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r}: marq envs do not render")
        mode = AutoresetMode(autoreset_mode)
        if mode == AutoresetMode.DISABLED:
            raise ValueError("autoreset_mode DISABLED is not supported: use NEXT_STEP or SAME_STEP")
        self.run = run_settings(agent, profile, config, **settings)
        rust_mode = "next-step" if mode == AutoresetMode.NEXT_STEP else "same-step"
        self._v = _marq.VecEnv(json.dumps(self.run), int(num_envs), preference, rust_mode)
        self.num_envs = int(num_envs)
        self.single_observation_space, self.single_action_space, self.single_reward_space = _spaces(self._v.obs_dim)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = {"autoreset_mode": mode, "render_modes": []}
        self.render_mode = None
        self.vector_reward = vector_reward
        self._seeded = False

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed if isinstance(seed, int) else None)
        n = self.num_envs
        if isinstance(seed, int):
            seeds = [seed + i for i in range(n)]
        elif seed is None:
            seeds = None if self._seeded else [_fresh_seed(self.np_random) for _ in range(n)]
        else:
            if len(seed) != n:
                raise ValueError(f"{len(seed)} seeds for {n} envs")
            seeds = [_fresh_seed(self.np_random) if s is None else int(s) for s in seed]
        self._seeded = True
        obs = self._v.reset(seeds)
        return obs, {"preference": np.array(self._v.preferences)}

    def step(self, actions):
        a = np.ascontiguousarray(actions, dtype=np.float32)
        if a.shape != (self.num_envs, 4):
            a = a.reshape(self.num_envs, 4)
        obs, rewards, terminated, truncated, objectives, final = self._v.step(a)
        info: dict[str, Any] = {"objectives": objectives}
        if final is not None:
            done = terminated | truncated
            final_obs = np.empty(self.num_envs, dtype=object)
            final_obs[:] = None
            for i in np.flatnonzero(done):
                final_obs[i] = final[i]
            info["final_obs"] = final_obs
            info["_final_obs"] = done
        reward = objectives.copy() if self.vector_reward else rewards.astype(np.float64)
        return obs, reward, terminated, truncated, info


def make(agent: str = "dist-err", profile: str | None = None, **kwargs) -> MarqEnv:
    """One env (as `gym.make("marq/Quad-v0", agent=..., ...)` without Gymnasium's wrappers)."""
    return MarqEnv(agent, profile, **kwargs)


def make_vec(agent: str = "dist-err", num_envs: int = 8, profile: str | None = None, **kwargs) -> MarqVectorEnv:
    """`num_envs` envs stepped together in Rust."""
    return MarqVectorEnv(num_envs, agent, profile, **kwargs)
