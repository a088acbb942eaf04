"""marq from Python: the quadrotor training environment of marq (the model-assisted RL of Javeed,
"Model-assisted Reinforcement Learning of a Quadrotor") as Gymnasium environments, stepped in Rust,
plus training runs, trained models and sweeps (this machine, Ray, Slurm) that write and read marq
model directories. The package also installs marq's commands: `policy`, `sil`, `sim`, `autopilot`.

    import gymnasium as gym, marq
    env = gym.make("marq/DistErr-v0", wind="0.05,x")
    envs = marq.make_vec("dist-err", num_envs=64)
    model = marq.load("models/dist-err")
    print(marq.evaluate(model, episodes=5)["mean_return"])

The env is marq's own training env (learn::env::QuadEnv: the autopilot's RL step, PID, executor and
observer over the CF2X physics), not a re-implementation; see marq.env.
"""

import gymnasium as _gym

from . import _marq
from .env import MarqEnv, MarqVectorEnv, make, make_vec, resolve, run_settings
from .model import MarqModel, evaluate, load
from .train import train

__version__: str = _marq.__version__
AGENTS: tuple[str, ...] = tuple(_marq.names()[0])
PROFILES: tuple[str, ...] = tuple(_marq.names()[1])

__all__ = [
    "AGENTS",
    "IDS",
    "PROFILES",
    "MarqEnv",
    "MarqModel",
    "MarqVectorEnv",
    "__version__",
    "evaluate",
    "load",
    "make",
    "make_vec",
    "resolve",
    "run_settings",
    "train",
]

# One id per agent of the paper (physical profile; profile=... picks another, e.g. paper-code),
# the flight profile's planner, and the generic one that takes agent= and profile=.
_IDS = {
    "Quad": {},
    "Baseline": {"agent": "baseline"},
    "Dist": {"agent": "dist"},
    "DistErr": {"agent": "dist-err"},
    "DistErrU": {"agent": "dist-err-u"},
    "DistErrLearned": {"agent": "dist-err-learned"},
    "Ser": {"agent": "ser"},
    "Flight": {"agent": "ser", "profile": "flight"},
}
#: The registered Gymnasium ids.
IDS: tuple[str, ...] = tuple(f"marq/{name}-v0" for name in _IDS)
for _name, _kwargs in _IDS.items():
    _id = f"marq/{_name}-v0"
    if _id not in _gym.registry:
        _gym.register(
            _id,
            entry_point="marq.env:MarqEnv",
            vector_entry_point="marq.env:MarqVectorEnv",
            kwargs=_kwargs,
            disable_env_checker=False,
        )
