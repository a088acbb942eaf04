"""The `marq` Python package's envs: Gymnasium's env checker on every profile's env, the vector env
against Gymnasium's own SyncVectorEnv of the same envs, the rewards, seeding, bad input, run files,
and training from Python against the `policy` binary (both are marq's trainer: identical weights).

Costs about 10 s (the training runs are 1,024 steps)."""

from __future__ import annotations

import json
import subprocess
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import marq
from conftest import RELEASE, ROOT

DIMS = {"baseline": 12, "dist": 12, "dist-err": 15, "dist-err-u": 15, "lstm": 15, "ser": 16, "ser-w0.50": 15}


def checked(env):
    """check_env, with its two warnings about an unbounded Box (the state is unbounded) allowed."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    other = [str(w.message) for w in caught if "infinity" not in str(w.message)]
    assert not other, other


@pytest.mark.parametrize("agent", sorted(DIMS))
def test_every_paper_agent_s_env_passes_gymnasium_s_checker(agent):
    env = marq.make(agent)
    checked(env)
    assert env.observation_space.shape == (DIMS[agent],)
    assert env.action_space.shape == (4,)


def test_the_flight_profile_and_the_registered_ids():
    env = gym.make("marq/Flight-v0")
    checked(env.unwrapped)
    assert env.observation_space.shape == (30,)
    assert env.unwrapped.action_s == 0.2
    assert marq.make("dist-err").action_s == 2.0
    for name, dim in [("Baseline", 12), ("DistErr", 15), ("Ser", 16)]:
        assert gym.make(f"marq/{name}-v0").observation_space.shape == (dim,)
    assert gym.make("marq/Quad-v0", agent="dist", profile="physical").observation_space.shape == (12,)
    assert set(marq.PROFILES) >= {"physical", "flight"}


def rollout(env, seed, steps, rng_seed=0):
    rng = np.random.default_rng(rng_seed)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(steps):
        obs, r, te, tr, info = env.step(rng.uniform(-1, 1, 4).astype(np.float32))
        out.append((obs, r, te, tr, info["objectives"]))
        if te or tr:
            obs, _ = env.reset()
            out.append(obs)
    return out


def test_seeds_fix_episodes_and_the_reward_is_the_agent_s_utility():
    env = marq.make("dist-err")
    a, b = rollout(env, 3, 120), rollout(marq.make("dist-err"), 3, 120)
    for x, y in zip(a, b):
        for u, v in zip(x if isinstance(x, tuple) else (x,), y if isinstance(y, tuple) else (y,)):
            np.testing.assert_array_equal(u, v)
    c = rollout(marq.make("dist-err"), 4, 120)
    # Another seed starts the training wind schedule at another phase.
    assert any(not np.array_equal(x[0], y[0]) for x, y in zip(a[1:], c[1:]) if isinstance(x, tuple))
    # 102 steps an episode, truncated; the reward is R_nav + 0.5·R_err.
    steps = [x for x in a if isinstance(x, tuple)]
    assert [i for i, s in enumerate(steps) if s[3]] == [101]
    for _, r, _, _, (nav, err) in steps:
        assert r == pytest.approx(nav + 0.5 * err, rel=1e-5, abs=1e-6)
    # The vector reward, and ser's utility u_w = R_nav + λ·w·R_err at a fixed w.
    v = marq.make("ser", preference=0.3, vector_reward=True)
    v.reset(seed=0)
    _, r, *_ , info = v.step(np.ones(4, np.float32))
    np.testing.assert_array_equal(r, info["objectives"])
    u = marq.make("ser", preference=0.3, lam=30)
    obs, _ = u.reset(seed=0)
    assert obs[15] == pytest.approx(0.3)
    _, r, _, _, info = u.step(np.ones(4, np.float32))
    nav, err = info["objectives"]
    assert r == pytest.approx(nav + 30 * 0.3 * err, rel=1e-5)


def assert_same_infos(ours, theirs, where=""):
    """Two vector infos alike: the same keys and masks, values of the same dtype and shape."""
    assert set(ours) == set(theirs), f"{where}: {sorted(ours)} vs {sorted(theirs)}"
    for k, v in theirs.items():
        if isinstance(v, dict):
            assert_same_infos(ours[k], v, f"{where}.{k}")
        elif v.dtype == object:
            assert ours[k].dtype == object, f"{where}.{k}"
            for x, y in zip(ours[k], v):
                if y is None or isinstance(y, str):
                    assert x == y, f"{where}.{k}"
                else:
                    np.testing.assert_array_equal(x, y, err_msg=f"{where}.{k}")
        else:
            assert ours[k].dtype == v.dtype and ours[k].shape == v.shape, f"{where}.{k}: {ours[k].dtype} vs {v.dtype}"
            np.testing.assert_array_equal(ours[k], v, err_msg=f"{where}.{k}")


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_the_vector_env_steps_exactly_as_sync_vector_env(mode):
    n, kw = 3, dict(agent="ser", wind="paper-training")
    ours = marq.MarqVectorEnv(n, autoreset_mode=mode, **kw)
    sync = SyncVectorEnv([lambda: marq.MarqEnv(**kw) for _ in range(n)], autoreset_mode=mode)
    o1, i1 = ours.reset(seed=11)
    o2, i2 = sync.reset(seed=11)
    np.testing.assert_array_equal(o1, o2)
    assert_same_infos(i1, i2, "reset")
    rng = np.random.default_rng(5)
    ends = 0
    for t in range(230):
        a = rng.uniform(-1.2, 1.2, (n, 4)).astype(np.float32)
        s1, s2 = ours.step(a), sync.step(a)
        for x, y in zip(s1[:4], s2[:4]):
            np.testing.assert_array_equal(x, y, err_msg=f"step {t}")
        # Every info and mask, final_obs and final_info included, as SyncVectorEnv gathers them.
        assert_same_infos(s1[4], s2[4], f"step {t}")
        ends += int((s1[2] | s1[3]).sum())
    assert ends == 2 * n, "every env ran two 102-step episodes"


def test_a_short_vectorised_rollout_of_every_profile():
    for agent, profile, dim in [("dist-err", "physical", 15), ("ser", "flight", 30)]:
        v = marq.make_vec(agent, num_envs=16, profile=profile)
        obs, info = v.reset(seed=0)
        assert obs.shape == (16, dim) and obs.dtype == np.float32
        for _ in range(20):
            obs, r, te, tr, info = v.step(v.action_space.sample())
            assert r.shape == (16,) and np.isfinite(r).all()
            assert info["objectives"].shape == (16, 2)
        assert v.observation_space.contains(obs)
    flight = marq.make_vec("ser", num_envs=2, profile="flight")
    flight.reset(seed=1)
    # Each flight env draws its own episode.
    assert not np.array_equal(*flight.reset(seed=1)[0])


def test_bad_input_is_refused_with_a_message():
    env = marq.make("dist")
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(4))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="non-finite"):
        env.step(np.array([0, np.nan, 0, 0]))
    with pytest.raises(ValueError, match=r"shape \(4,\)"):
        env.step(np.zeros(3))
    for kw, msg in [
        (dict(agent="ppo"), "unknown agent"),
        (dict(agent="dist", lamda=3), "unknown setting `lamda`"),
        (dict(agent="dist", ppo={"learning_rat": 1}), "ppo.learning_rat"),
        (dict(agent="dist", wind="breezy"), "wind"),
        (dict(agent="dist", preference=0.5), "takes no preference"),
        (dict(agent="ser", preference=2.0), "not a weight"),
        (dict(agent="dist-err-learned"), "ideal_model"),
        (dict(agent="ser", profile="flight", wind="calm"), "draws each episode's wind"),
    ]:
        with pytest.raises(ValueError, match=msg):
            marq.make(**kw)
    v = marq.make_vec("dist", num_envs=2)
    with pytest.raises(RuntimeError, match="reset"):
        v.step(np.zeros((2, 4)))
    v.reset(seed=0)
    with pytest.raises(ValueError):
        v.step(np.zeros((3, 4)))
    with pytest.raises(ValueError, match="1 seeds for 2 envs"):
        v.reset(seed=[1])


def test_run_files_build_the_same_env_as_arguments(tmp_path):
    f = tmp_path / "run.toml"
    f.write_text('agent = "dist-err"\nwind = "0.05,xz"\nepisode_steps = 30\n[reward]\nerr = 0.25\n')
    a = marq.make(config=f)
    b = marq.make("dist-err", wind="0.05,xz", episode_steps=30, reward={"err": 0.25})
    ra, rb = rollout(a, 2, 40), rollout(b, 2, 40)
    assert len(ra) == len(rb)
    for x, y in zip(ra, rb):
        if isinstance(x, tuple):
            assert x[1] == y[1] and x[3] == y[3]
    steps = [x for x in ra if isinstance(x, tuple)]
    assert [i for i, s in enumerate(steps) if s[3]] == [29]
    assert steps[0][1] == pytest.approx(steps[0][4][0] + 0.25 * steps[0][4][1], rel=1e-5)
    # Arguments win over the file.
    assert marq.make(config=f, episode_steps=5).run["episode_steps"] == 5
    assert marq.resolve(a.run)["reward"] == {"nav": 1.0, "err": 0.25, "action": 0.0}


def test_training_from_python_is_the_policy_binary_s_training(tmp_path):
    run = dict(agent="dist", steps=1024, envs=2, seed=3, ppo={"n_steps": 256})
    r = marq.train(tmp_path / "py", **run)
    assert r["steps"] == 1024 and (tmp_path / "py" / "card.json").exists()
    cli = subprocess.run(
        [str(RELEASE / "policy"), "train", "--agent", "dist", "--steps", "1024", "--envs", "2",
         "--seed", "3", "--set", "ppo.n_steps=256", "--out", str(tmp_path / "cli"), "--quiet"],
        capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert cli.returncode == 0, cli.stderr
    assert (tmp_path / "py" / "model.safetensors").read_bytes() == (tmp_path / "cli" / "model.safetensors").read_bytes()
    card = json.loads((tmp_path / "py" / "card.json").read_text())
    assert card["training"]["envs"] == 2 and card["training"]["ppo"]["n_steps"] == 256
    assert card["n_envs"] == 2
    header = (tmp_path / "py" / "progress.csv").read_text().splitlines()[0].split(",")
    for k in ["rollout/ep_rew_mean", "time/fps", "time/total_timesteps", "train/approx_kl",
              "train/entropy_loss", "train/value_loss", "train/policy_gradient_loss", "train/learning_rate"]:
        assert k in header
    # The card is a run file: the same run again, from it.
    again = marq.train(tmp_path / "again", config=tmp_path / "py" / "card.json")
    assert again["final_mean_return"] == r["final_mean_return"]
