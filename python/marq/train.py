"""Training a marq run from Python: marq's own PPO (MLP or LSTM) in Rust, the same as `policy train`,
writing a model directory (card.json with every setting, model.safetensors, curve.csv, progress.csv
with stable-baselines3's column names, curve.png) that the autopilot flies and `policy eval` reads.
Ctrl-C stops it after the update under way, with the model as it stands saved (and resumable)."""

from __future__ import annotations

import json
import os
import sys
from typing import Any, Optional, Union

from . import _marq
from .env import Config, run_settings


def train(out: Union[str, "os.PathLike[str]"], agent: Optional[str] = None, profile: Optional[str] = None, *,
          config: Config = None, resume: bool = False, overwrite: bool = False, progress: bool = False,
          **settings: Any) -> dict[str, Any]:
    """Trains the run (`config` and `settings` as `run_settings` takes them) into `out`; returns
    {steps, wall_s, final_mean_return, model_dir, stopped}. Holds no GIL while it trains.

    A model already in `out` is refused unless `overwrite=True`; `resume=True` continues a run
    that was stopped or interrupted. `progress` shows a bar on a terminal and a line every 5% of
    the run elsewhere (a notebook, a log). Ctrl-C (KeyboardInterrupt) ends the run after the
    current update: the model as it stands is saved in `out` (its card's `steps` says how far it
    got), and KeyboardInterrupt is raised, so a script stops there; `resume=True` continues it."""
    run = run_settings(agent, profile, config, **settings)
    report: dict[str, Any] = json.loads(_marq.train(json.dumps(run), os.fspath(out), resume, progress, overwrite))
    if report["stopped"]:
        msg = (f"marq.train stopped after {report['steps']} steps; the model as it stands is in "
               f"{report['model_dir']} (resume=True continues it)")
        print(msg, file=sys.stderr)
        raise KeyboardInterrupt(msg)
    return report
