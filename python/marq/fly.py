"""Fly a trained model from the command line: episodes in its own training env (or a registered
id), any env setting on top, the returns, successes and ends printed, and the first episode
written as an MP4 or GIF to watch.

    python -m marq.fly models/flight --episodes 5 --video flight.mp4
    python -m marq.fly models/dist-err --set wind=0.075,xyz --set start=[2,0,0] --video dist-err.gif
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any, Optional

from .model import evaluate, load


def _setting(text: str) -> tuple[str, Any]:
    key, sep, raw = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"--set {text!r}: write KEY=VALUE, e.g. wind=0.075,xyz or start=[2,0,0]")
    try:
        value: Any = json.loads(raw)
    except ValueError:
        value = raw
    return key, value


def main(argv: Optional[list[str]] = None) -> int:
    p = argparse.ArgumentParser(prog="python -m marq.fly", description=__doc__.splitlines()[0])
    p.add_argument("model", help="a model directory (card.json + model.safetensors)")
    p.add_argument("--env", help="a registered id (default: the model's own training env)")
    p.add_argument("--episodes", type=int, default=5)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--set", dest="settings", type=_setting, action="append", default=[], metavar="KEY=VALUE",
                   help="an env setting, the value as JSON or a bare string (repeatable)")
    p.add_argument("--video", help="write the first episode to this .mp4 or .gif")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    a = p.parse_args(argv)
    try:
        model = load(a.model)
        r = evaluate(model, a.env, episodes=a.episodes, seed=a.seed, video=a.video, **dict(a.settings))
    except (ValueError, ImportError, RuntimeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if a.json:
        print(json.dumps(r))
    else:
        print(f"{model.agent} ({model.profile}): {r['episodes']} episodes, mean return {r['mean_return']:.3f} "
              f"± {r['std_return']:.3f}, success {r['success_rate']:.0%}, final distance "
              f"{r['mean_final_distance']:.3f} m, ends {r['ends']}")
        if a.video:
            print(f"video of episode 1: {a.video}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
