"""Training a marq run from Python: marq's own PPO (MLP or LSTM) in Rust, the same as `policy train`,
writing a model directory (card.json with every setting, model.safetensors, curve.csv, progress.csv
with stable-baselines3's column names, curve.png) that the autopilot flies and `policy eval` reads."""

from __future__ import annotations

import json
from pathlib import Path

from . import _marq
from .env import run_settings


def train(out: str | Path, agent: str | None = None, profile: str | None = None, *, config=None,
          resume: bool = False, progress: bool = False, **settings) -> dict:
    """Trains the run (`config` and `settings` as `run_settings` takes them) into `out`; returns
    {steps, wall_s, final_mean_return, model_dir}. Holds no GIL while it trains."""
    run = run_settings(agent, profile, config, **settings)
    return json.loads(_marq.train(json.dumps(run), str(out), resume, progress))
