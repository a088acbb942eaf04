"""Gymnasium environments over marq's training env.

`MarqEnv` is one `learn::env::QuadEnv` and `MarqVectorEnv` N of them stepped in parallel in Rust
(Gymnasium's vector API, NEXT_STEP or SAME_STEP autoreset). An env is described by the same
settings as a training run (`policy train --config`): agent, profile, wind, reward weights, λ,
episode_steps, start, goal, the flight task, ideal_model, given as keyword arguments, a dict or a
run file (TOML/JSON, or a model directory's card.json), in that order of precedence. A wind the
vehicle cannot fly against, or a start or goal outside the arena, is refused with the range.

Observations are float32 (12-d kinematic for baseline/dist, 15-d with the action errors for
dist-err/dist-err-u/lstm/dist-err-learned, 16-d with the preference w for ser, 30-d for the
flight profile); actions are [dx, dy, dz, speed] in [-1, 1] (clipped), shape (4,). `info` holds
the vector reward [R_nav, R_err] (`objectives`; `vector_reward=True` returns it as the reward, as
MO-Gymnasium's envs do, with `reward_space`), the vehicle's `position`, the `goal`, the
`distance` to it, `is_success` (arrived: handed to the hold, or within 5 cm where no hold takes
over), `crashed` (upside down), `out_of_fence`, `action_error` (the leaky error state), `wind` [N],
and on an episode's last step `end`: arrived, crashed, fence, out-of-arena, non-finite or
time-limit. Every profile ends an episode whose vehicle leaves the arena (20 m from the origin,
20 m up) or whose state stops being finite. Seeding: `reset(seed=s)` re-seeds the wind schedule's
phase, the flight task's draws and ser's preference draws; the vector env gives env i the seed
s + i, and steps (infos and their masks included) exactly as `gymnasium.vector.SyncVectorEnv` of
the same envs.

`render_mode="rgb_array"` draws a frame (the vehicle, its path and the goal from a camera that
follows; in software, no display or GPU); `"human"` shows it in a pygame window (`pip install
'marq[human]'`). `copy.deepcopy` copies an env mid-episode; pickling carries its settings (as
Gymnasium's own envs, `EzPickle`): an unpickled env starts unreset.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import os
import sys
from pathlib import Path
from typing import Any, Mapping, Optional, Union

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.envs.registration import EnvSpec
from gymnasium.error import DependencyNotInstalled
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _marq

_SEED_BOUND = 2**63
#: A run file's path, or its settings as a mapping.
Config = Union[str, "os.PathLike[str]", Mapping[str, Any], None]
#: Frames per second a recorded video plays at: one frame per RL step, so the physical profile's
#: 2 s actions play 20× faster than they flew, the flight profile's 0.2 s ones 2×.
RENDER_FPS = 10
RENDER_SIZE = (480, 360)
_FACT_KEYS = ("position", "goal", "distance", "is_success", "crashed", "out_of_fence", "action_error", "wind")
_RESET_KEYS = ("position", "goal", "distance", "wind")


def run_settings(agent: Optional[str] = None, profile: Optional[str] = None, config: Config = None,
                 **settings: Any) -> dict[str, Any]:
    """The run of an env or a training as a dict: `config` (a run file's path, or a dict) with
    `agent`, `profile` and `settings` on top (`lam` stands for `lambda`, a Python keyword).
    Relative paths are the file's for a file, the working directory's for arguments."""
    if "lam" in settings:
        settings["lambda"] = settings.pop("lam")
    if isinstance(config, (str, os.PathLike)):
        base = _marq.read_run_file(os.fspath(config))
    else:
        base = _marq.merge_run("{}", _json(dict(config or {})))
    top = dict(settings)
    if agent is not None:
        top["agent"] = agent
    if profile is not None:
        top["profile"] = profile
    run: dict[str, Any] = json.loads(_marq.merge_run(base, _json(top)))
    run.setdefault("agent", "dist-err")
    return run


def _json(settings: Mapping[str, Any]) -> str:
    try:
        return json.dumps(settings, allow_nan=False)
    except ValueError as e:
        raise ValueError(f"a setting is not a finite number ({e}): {dict(settings)}") from None
    except TypeError as e:
        raise ValueError(f"a setting is not a number, string, list or dict: {e}") from None


def resolve(run: Mapping[str, Any]) -> dict[str, Any]:
    """Every knob of `run`, resolved onto the agent's defaults (what a model card records)."""
    resolved: dict[str, Any] = json.loads(_marq.resolve(json.dumps(dict(run))))
    return resolved


def _spaces(obs_dim: int) -> tuple[spaces.Box, spaces.Box, spaces.Box]:
    obs = spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32)
    act = spaces.Box(-1.0, 1.0, (4,), np.float32)
    rew = spaces.Box(-np.inf, np.inf, (2,), np.float32)
    return obs, act, rew


def _fresh_seed(rng: np.random.Generator) -> int:
    return int(rng.integers(_SEED_BOUND))


def _step_info(objectives: tuple[float, float], facts: tuple[Any, ...]) -> dict[str, Any]:
    pos, goal, dist, success, crashed, fence, err, wind, end = facts
    info: dict[str, Any] = {
        "objectives": np.array(objectives, dtype=np.float32),
        "position": np.array(pos),
        "goal": np.array(goal),
        "distance": float(dist),
        "is_success": bool(success),
        "crashed": bool(crashed),
        "out_of_fence": bool(fence),
        "action_error": np.array(err),
        "wind": np.array(wind),
    }
    if end is not None:
        info["end"] = end
    return info


def _reset_info(preference: float, facts: tuple[Any, ...]) -> dict[str, Any]:
    pos, goal, dist, _, _, _, _, wind, _ = facts
    return {"preference": float(preference), "position": np.array(pos), "goal": np.array(goal),
            "distance": float(dist), "wind": np.array(wind)}


def _has_display() -> bool:
    return sys.platform in ("darwin", "win32") or bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


class _Window:
    """The "human" render mode's pygame window (pygame is what Gymnasium's own envs use)."""

    def __init__(self, size: tuple[int, int], title: str):
        try:
            import pygame
        except ImportError as e:
            raise DependencyNotInstalled(
                'render_mode="human" draws in a pygame window: pip install "marq[human]" (or pygame)') from e
        if not _has_display():
            raise RuntimeError('render_mode="human" needs a display (no DISPLAY or WAYLAND_DISPLAY is set): '
                               'use render_mode="rgb_array", e.g. with gymnasium.wrappers.RecordVideo')
        self.pygame = pygame
        pygame.init()
        pygame.display.set_caption(title)
        self.screen = pygame.display.set_mode(size)
        self.clock = pygame.time.Clock()

    def show(self, frame: np.ndarray) -> None:
        pg = self.pygame
        pg.event.pump()
        surface = pg.surfarray.make_surface(np.transpose(frame, (1, 0, 2)))
        self.screen.blit(surface, (0, 0))
        pg.display.flip()
        self.clock.tick(RENDER_FPS)

    def close(self) -> None:
        self.pygame.display.quit()


class MarqEnv(gym.Env):  # type: ignore[type-arg]
    """One marq training env. `preference` fixes ser's w (otherwise drawn per episode, as in
    training); `vector_reward` returns [R_nav, R_err] as the reward; `render_mode` "rgb_array" or
    "human", frames of `render_size` (width, height) pixels."""

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": RENDER_FPS}

    def __init__(self, agent: Optional[str] = None, profile: Optional[str] = None, *, config: Config = None,
                 preference: Optional[float] = None, vector_reward: bool = False,
                 render_mode: Optional[str] = None, render_size: tuple[int, int] = RENDER_SIZE,
                 **settings: Any):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r}: one of {self.metadata['render_modes']} or None")
        self._args = dict(agent=agent, profile=profile, config=config, preference=preference,
                          vector_reward=vector_reward, render_mode=render_mode, render_size=render_size, **settings)
        self.run = run_settings(agent, profile, config, **settings)
        self._env = _marq.Env(json.dumps(self.run), preference)
        self.observation_space, self.action_space, self.reward_space = _spaces(self._env.obs_dim)
        self.vector_reward = vector_reward
        self.obs_names = tuple(self._env.obs_names)
        self.action_s = self._env.action_s
        self.episode_steps = self._env.episode_steps
        self.render_mode = render_mode
        self.render_size = (int(render_size[0]), int(render_size[1]))
        self._window: Optional[_Window] = None
        self._seeded = False
        self._spec: Optional[EnvSpec] = None

    # `gym.make` sets the spec; its max_episode_steps is the env's own episode length (the env
    # truncates there itself, so no TimeLimit wrapper is registered to cut it elsewhere).
    @property  # type: ignore[override]
    def spec(self) -> Optional[EnvSpec]:
        if self._spec is None:
            return None
        return dataclasses.replace(self._spec, max_episode_steps=self.episode_steps)

    @spec.setter
    def spec(self, value: Optional[EnvSpec]) -> None:
        self._spec = value

    def reset(self, *, seed: Optional[int] = None,
              options: Optional[dict[str, Any]] = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if seed is None and not self._seeded:
            seed = _fresh_seed(self.np_random)
        self._seeded = True
        obs = self._env.reset(seed)
        if self.render_mode == "human":
            self.render()
        return obs, _reset_info(self._env.preference, self._env.facts())

    def step(self, action: Any) -> tuple[np.ndarray, Any, bool, bool, dict[str, Any]]:
        a = np.asarray(action, dtype=np.float32)
        if a.shape != (4,):
            raise ValueError(f"an action has shape (4,), [dx, dy, dz, speed] in [-1, 1], not {a.shape}")
        obs, reward, terminated, truncated, objectives, facts = self._env.step(np.ascontiguousarray(a))
        info = _step_info(objectives, facts)
        if self.render_mode == "human":
            self.render()
        return obs, (info["objectives"].copy() if self.vector_reward else float(reward)), terminated, truncated, info

    def render(self) -> Optional[np.ndarray]:  # type: ignore[override]
        """The frame now (rgb_array: height × width × 3 uint8); in "human" mode it is shown."""
        if self.render_mode is None:
            gym.logger.warn('render() without a render_mode: make the env with render_mode="rgb_array"')
            return None
        frame: np.ndarray = self._env.render(*self.render_size)
        if self.render_mode == "human":
            if self._window is None:
                self._window = _Window(self.render_size, f"marq {self.run.get('agent')}")
            self._window.show(frame)
            return None
        return frame

    def close(self) -> None:
        if self._window is not None:
            self._window.close()
            self._window = None

    def set_preference(self, w: float) -> None:
        """Fix ser's w from the next episode on (an env made with preference=None draws its own)."""
        self._env.set_preference(float(w))

    @property
    def position(self) -> np.ndarray:
        """The vehicle's true position [m]."""
        return np.array(self._env.position)

    def __deepcopy__(self, memo: dict[int, Any]) -> "MarqEnv":
        new = self.__class__.__new__(self.__class__)
        memo[id(self)] = new
        for k, v in self.__dict__.items():
            setattr(new, k, None if k == "_window" else copy.deepcopy(v, memo))
        return new

    def __getstate__(self) -> dict[str, Any]:
        return {"args": self._args, "spec": self._spec}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(**state["args"])  # type: ignore[misc]
        self._spec = state["spec"]


def _vector_infos(table: dict[str, np.ndarray], keys: tuple[str, ...], into: dict[str, Any]) -> None:
    """The facts of the lanes in `table["_mask"]` as SyncVectorEnv's `_add_info` gathers them."""
    mask = table["_mask"]
    if not mask.any():
        return
    for k in keys:
        v = np.where(mask.reshape((-1,) + (1,) * (table[k].ndim - 1)), table[k], 0)
        v = v.astype(table[k].dtype)
        if k in into:
            into[k] = np.where(into[f"_{k}"].reshape((-1,) + (1,) * (v.ndim - 1)), into[k], v)
            into[f"_{k}"] = into[f"_{k}"] | mask
        else:
            into[k], into[f"_{k}"] = v, mask.copy()


def _vector_ends(table: dict[str, np.ndarray], into: dict[str, Any]) -> None:
    ended = table["_mask"] & (table["end"] > 0)
    if ended.any():
        end = np.full(len(ended), None, dtype=object)
        for i in np.flatnonzero(ended):
            end[i] = _marq.END_NAMES[int(table["end"][i])]
        into["end"], into["_end"] = end, ended


class MarqVectorEnv(VectorEnv):  # type: ignore[type-arg]
    """`num_envs` marq training envs stepped together in Rust on every core (Gymnasium's vector
    API). Infos as `SyncVectorEnv` gathers the single envs' (each key with its `_key` mask):
    `objectives` (num_envs × 2, [R_nav, R_err]) and the other step facts, `end` on an env's last
    step; with SAME_STEP autoreset `final_obs`, `final_info` and their masks."""

    def __init__(self, num_envs: int = 8, agent: Optional[str] = None, profile: Optional[str] = None, *,
                 config: Config = None, preference: Optional[float] = None,
                 autoreset_mode: Union[AutoresetMode, str] = AutoresetMode.NEXT_STEP,
                 vector_reward: bool = False, render_mode: Optional[str] = None, **settings: Any):
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r}: the vector env does not render; "
                             "render one MarqEnv (render_mode='rgb_array') beside it")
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

    def reset(self, *, seed: Union[int, list[Optional[int]], None] = None,
              options: Optional[dict[str, Any]] = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed if isinstance(seed, int) else None)
        n = self.num_envs
        seeds: Optional[list[int]]
        if isinstance(seed, int):
            seeds = [seed + i for i in range(n)]
        elif seed is None:
            seeds = None if self._seeded else [_fresh_seed(self.np_random) for _ in range(n)]
        else:
            if len(seed) != n:
                raise ValueError(f"{len(seed)} seeds for {n} envs")
            seeds = [_fresh_seed(self.np_random) if s is None else int(s) for s in seed]
        self._seeded = True
        obs, table = self._v.reset(seeds)
        info: dict[str, Any] = {"preference": np.array(self._v.preferences), "_preference": np.ones(n, bool)}
        _vector_infos(table, _RESET_KEYS, info)
        return obs, info

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        a = np.asarray(actions, dtype=np.float32)
        if a.shape != (self.num_envs, 4):
            raise ValueError(f"actions have shape {a.shape}; this vector env takes ({self.num_envs}, 4)")
        obs, rewards, terminated, truncated, objectives, final, stepped, reset = self._v.step(np.ascontiguousarray(a))
        same_step = final is not None
        info: dict[str, Any] = {}
        # What each env's own info would be this step: its step's, or (reset this step) its reset's.
        live = stepped["_mask"] & ~reset["_mask"]
        step_table = dict(stepped, _mask=live)
        if live.any():
            info["objectives"] = np.where(live[:, None], objectives, 0).astype(np.float32)
            info["_objectives"] = live.copy()
        _vector_infos(step_table, _FACT_KEYS, info)
        _vector_ends(step_table, info)
        if reset["_mask"].any():
            prefs = np.array(self._v.preferences)
            info["preference"] = np.where(reset["_mask"], prefs, 0.0)
            info["_preference"] = reset["_mask"].copy()
            _vector_infos(reset, _RESET_KEYS, info)
        if same_step:
            done = terminated | truncated
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(done):
                final_obs[i] = final[i]
            final_info: dict[str, Any] = {
                "objectives": np.where(done[:, None], objectives, 0).astype(np.float32),
                "_objectives": done.copy(),
            }
            done_table = dict(stepped, _mask=done)
            _vector_infos(done_table, _FACT_KEYS, final_info)
            _vector_ends(done_table, final_info)
            info["final_obs"], info["_final_obs"] = final_obs, done
            info["final_info"], info["_final_info"] = final_info, done.copy()
        reward = objectives.copy() if self.vector_reward else rewards.astype(np.float64)
        return obs, reward, terminated, truncated, info


def make(agent: str = "dist-err", profile: Optional[str] = None, **kwargs: Any) -> MarqEnv:
    """One env (as `gym.make("marq/Quad-v0", agent=..., ...)` without Gymnasium's wrappers)."""
    return MarqEnv(agent, profile, **kwargs)


def make_vec(agent: str = "dist-err", num_envs: int = 8, profile: Optional[str] = None, **kwargs: Any) -> MarqVectorEnv:
    """`num_envs` envs stepped together in Rust."""
    return MarqVectorEnv(num_envs, agent, profile, **kwargs)
