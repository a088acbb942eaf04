"""Trained marq models from Python: `load(dir)` gives the model a directory holds (what `policy
train`, `marq.train` or a sweep wrote, or a shipped one such as models/dist-err), whose
`predict` follows stable-baselines3's (`predict(obs, state, episode_start, deterministic)` →
(action, state)), so SB3's `evaluate_policy` takes it too; `evaluate` flies it for a number of
episodes in its own training env or any marq env and reports returns, successes and how the
episodes ended, optionally writing a video of the first one.

    model = marq.load("models/dist-err")
    action, _ = model.predict(obs)                      # the action the autopilot would fly
    report = marq.evaluate(model, episodes=10, wind="0.075,xyz", start=[2, 0, 0])
"""

from __future__ import annotations

import collections
import json
import os
from pathlib import Path
from typing import Any, Optional, Union

import gymnasium as gym
import numpy as np

from . import _marq
from .env import MarqEnv

PathLike = Union[str, "os.PathLike[str]"]


class MarqModel:
    """A trained policy: its card (`card`, a dict), the env it trained in (`make_env`), and
    actions (`predict`). The deterministic action is the network's mean clipped to [-1, 1], the
    action the autopilot flies; `deterministic=False` adds the exploration noise it trained with
    (around that clipped mean)."""

    def __init__(self, path: PathLike):
        self.path = Path(os.fspath(path))
        self._m = _marq.Model(str(self.path))
        self.card: dict[str, Any] = json.loads(self._m.card)
        self.agent: str = self.card["agent"]
        self.profile: str = self.card.get("profile", "physical")
        self.recurrent: bool = self._m.recurrent
        self._rng = np.random.default_rng()
        self._state = 0

    @property
    def obs_dim(self) -> int:
        return int(self._m.obs_dim)

    def make_env(self, **kwargs: Any) -> MarqEnv:
        """The env the model trained in (the card's recorded settings, else its agent and profile),
        with `kwargs` (any env setting: wind, start, goal, episode_steps, render_mode, …) on top."""
        if "training" in self.card:
            return MarqEnv(config=self.path / "card.json", **kwargs)
        return MarqEnv(self.agent, self.profile, **kwargs)

    def predict(self, observation: np.ndarray, state: Optional[Any] = None,
                episode_start: Optional[np.ndarray] = None,
                deterministic: bool = True) -> tuple[np.ndarray, Optional[Any]]:
        """The action for one observation (obs_dim,) or a batch (n, obs_dim), and the recurrent
        state to pass back on the next call (None for an MLP). As SB3's recurrent policies, a
        call without the previous call's state, or with `episode_start` true for a row, starts
        that row's memory afresh."""
        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        batch = np.ascontiguousarray(obs.reshape(1, -1) if single else obs)
        if batch.ndim != 2:
            raise ValueError(f"an observation has shape ({self.obs_dim},) or (n, {self.obs_dim}), not {obs.shape}")
        n = batch.shape[0]
        if self.recurrent:
            if state is None or state != self._state:
                self._m.reset(n, None)
            elif episode_start is not None:
                self._m.reset(n, [bool(s) for s in np.asarray(episode_start).reshape(-1)])
        actions = self._m.act(batch)
        if not deterministic:
            std = np.asarray(self._m.action_std, dtype=np.float32)
            actions = np.clip(actions + std * self._rng.standard_normal(actions.shape).astype(np.float32), -1, 1)
        new_state: Optional[Any] = None
        if self.recurrent:
            self._state += 1
            new_state = self._state
        return (actions[0] if single else actions), new_state

    def seed(self, seed: Optional[int] = None) -> None:
        """Seeds the exploration noise of `predict(deterministic=False)`."""
        self._rng = np.random.default_rng(seed)

    def __repr__(self) -> str:
        return f"MarqModel({str(self.path)!r}, agent={self.agent!r}, profile={self.profile!r})"


def load(path: PathLike) -> MarqModel:
    """The model in directory `path` (card.json + model.safetensors)."""
    return MarqModel(path)


def evaluate(model: Union[MarqModel, PathLike], env: Union[str, gym.Env, None] = None, *,  # type: ignore[type-arg]
             episodes: int = 10, seed: int = 0, deterministic: bool = True,
             video: Optional[PathLike] = None, **env_kwargs: Any) -> dict[str, Any]:
    """Flies `model` for `episodes` episodes (seeds seed, seed + 1, …) in `env`: a registered id
    (`"marq/DistErr-v0"`), an env, or None for the model's own training env; `env_kwargs` set
    the env (wind, start, goal, …). Returns {episodes, mean_return, std_return, returns, lengths,
    success_rate, mean_final_distance, ends: {end: count}}. `video` writes the first episode as
    an MP4 or GIF (by its suffix; `pip install "marq[video]"`)."""
    m = model if isinstance(model, MarqModel) else load(model)
    if episodes < 1:
        raise ValueError("episodes must be at least 1")
    if video is not None:
        env_kwargs.setdefault("render_mode", "rgb_array")
    if env is None:
        e: gym.Env = m.make_env(**env_kwargs)  # type: ignore[type-arg]
    elif isinstance(env, str):
        e = gym.make(env, **env_kwargs)
    else:
        e = env
    dim = e.observation_space.shape
    if dim != (m.obs_dim,):
        raise ValueError(f"{m.path} ({m.agent}) observes {m.obs_dim} entries, but this env gives {dim}: "
                         f"evaluate it on its own env (env=None) or one of its agent")
    writer = _VideoWriter(video) if video is not None else None
    returns, lengths, successes, distances = [], [], [], []
    ends: collections.Counter[str] = collections.Counter()
    try:
        for k in range(episodes):
            obs, _ = e.reset(seed=seed + k)
            state: Optional[Any] = None
            start = np.ones(1, bool)
            total, steps, info = 0.0, 0, {}
            if writer is not None and k == 0:
                writer.add(e.render())
            while True:
                action, state = m.predict(obs, state, start, deterministic)
                start = np.zeros(1, bool)
                obs, reward, terminated, truncated, info = e.step(action)
                total += float(np.sum(reward))
                steps += 1
                if writer is not None and k == 0:
                    writer.add(e.render())
                if terminated or truncated:
                    break
            returns.append(total)
            lengths.append(steps)
            successes.append(bool(info.get("is_success", False)))
            distances.append(float(info.get("distance", np.nan)))
            ends[str(info.get("end", "time-limit" if truncated else "terminated"))] += 1
    finally:
        if writer is not None:
            writer.close()
        if env is None or isinstance(env, str):
            e.close()
    return {
        "episodes": episodes,
        "mean_return": float(np.mean(returns)),
        "std_return": float(np.std(returns)),
        "returns": returns,
        "lengths": lengths,
        "success_rate": float(np.mean(successes)),
        "mean_final_distance": float(np.mean(distances)),
        "ends": dict(ends),
    }


class _VideoWriter:
    """Frames to an MP4 (imageio's ffmpeg) or a GIF (imageio's pillow), at the envs' frame rate."""

    def __init__(self, path: PathLike):
        try:
            import imageio.v2 as imageio
        except ImportError as e:
            raise ImportError('writing a video needs imageio: pip install "marq[video]"') from e
        from .env import RENDER_FPS

        self.path = Path(os.fspath(path))
        suffix = self.path.suffix.lower()
        if suffix not in (".mp4", ".gif"):
            raise ValueError(f"video {self.path}: write an .mp4 or a .gif")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if suffix == ".gif":
            self._w = imageio.get_writer(self.path, mode="I", duration=1000 / RENDER_FPS, loop=0)
        else:
            try:
                import imageio_ffmpeg  # noqa: F401
            except ImportError as e:
                raise ImportError('an MP4 needs imageio-ffmpeg: pip install "marq[video]" (or write a .gif)') from e
            self._w = imageio.get_writer(self.path, fps=RENDER_FPS, macro_block_size=8)

    def add(self, frame: Optional[np.ndarray]) -> None:
        if frame is not None:
            self._w.append_data(frame)

    def close(self) -> None:
        self._w.close()
