"""The `marq` package as a Gymnasium user meets it beyond stepping: what `info` says, the spec,
copies and pickles, bounds (absurd winds refused with the flyable range, the arena every profile
ends an episode at), frames and videos, trained models loaded and evaluated, training that
Ctrl-C stops with the model saved, a finished model not overwritten, progress in a log, the
optional dependencies' errors, and a user script type-checked with `mypy --strict`.

Costs about 40 s (a few short trainings, a video, mypy)."""

from __future__ import annotations

import copy
import json
import os
import pickle
import signal
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import marq
from conftest import RELEASE, ROOT, wait_until

MODELS = ROOT / "models"


def test_info_reports_where_the_vehicle_is_and_why_the_episode_ended():
    env = marq.make("dist-err", episode_steps=5)
    obs, info = env.reset(seed=0)
    assert set(info) == {"preference", "position", "goal", "distance", "wind"}
    np.testing.assert_array_equal(info["position"], [0, 0, 0])
    np.testing.assert_array_equal(info["goal"], [0, 0, 1])
    assert info["distance"] == pytest.approx(1.0)
    for t in range(5):
        obs, r, te, tr, info = env.step(np.array([0, 0, 1, 0], np.float32))
    assert tr and not te and info["end"] == "time-limit"
    assert set(info) >= {"objectives", "position", "goal", "distance", "is_success", "crashed",
                         "out_of_fence", "action_error", "wind", "end"}
    # Five moves straight up: closer to the goal by what it climbed; the error state is what the
    # agent observes (its last three entries).
    assert info["position"][2] > 0.2
    assert info["distance"] == pytest.approx(np.linalg.norm(info["goal"] - info["position"]))
    np.testing.assert_allclose(obs[12:15], info["action_error"], rtol=1e-5, atol=1e-6)
    assert not info["is_success"] and not info["crashed"] and not info["out_of_fence"]
    np.testing.assert_allclose(info["wind"], env.unwrapped._env.facts()[7])
    # The flight profile hands over at the goal: a success with end "arrived".
    f = marq.make("ser", profile="flight", preference=0.5)
    model = marq.load(MODELS / "flight")
    for seed in range(3):
        obs, info = f.reset(seed=seed)
        done = False
        while not done:
            a, _ = model.predict(obs)
            obs, r, te, tr, info = f.step(a)
            done = te or tr
        if info["end"] == "arrived":
            assert info["is_success"] and te
            break
    else:
        pytest.fail("the shipped flight planner arrived in none of three episodes")


def test_the_spec_says_the_episode_length_and_no_time_limit_wrapper_cuts_it():
    assert gym.make("marq/DistErr-v0").spec.max_episode_steps == 102
    assert gym.make("marq/Flight-v0").spec.max_episode_steps == 75
    env = gym.make("marq/DistErr-v0", episode_steps=150)
    assert env.spec.max_episode_steps == 150
    env.reset(seed=0)
    steps = 0
    while True:
        steps += 1
        *_, te, tr, _ = env.step(np.zeros(4, np.float32))
        if te or tr:
            break
    assert steps == 150


def test_an_env_deep_copies_mid_episode_and_pickles_its_settings():
    env = marq.make("ser", preference=0.3, wind="0.05,x")
    env.reset(seed=2)
    for _ in range(3):
        env.step(np.full(4, 0.5, np.float32))
    twin = copy.deepcopy(env)
    a = np.array([0.2, -0.1, 0.4, 0.0], np.float32)
    for _ in range(4):
        x, y = env.step(a), twin.step(a)
        np.testing.assert_array_equal(x[0], y[0])
        assert x[1] == y[1]
    # Pickling carries the settings (as Gymnasium's EzPickle envs): the copy starts anew.
    back = pickle.loads(pickle.dumps(env))
    assert back.run == env.run and back.observation_space == env.observation_space
    fresh = marq.make("ser", preference=0.3, wind="0.05,x")
    np.testing.assert_array_equal(back.reset(seed=9)[0], fresh.reset(seed=9)[0])
    made = gym.make("marq/DistErr-v0", wind="calm")
    again = pickle.loads(pickle.dumps(made))
    assert again.spec.kwargs["wind"] == "calm"


def test_an_action_of_another_shape_is_refused():
    env = marq.make("dist")
    env.reset(seed=0)
    for bad in [np.zeros((2, 2)), np.zeros((1, 4)), np.zeros(5), np.zeros(3)]:
        with pytest.raises(ValueError, match=r"shape \(4,\)"):
            env.step(bad)
    v = marq.make_vec("dist", num_envs=2)
    v.reset(seed=0)
    for bad in [np.zeros(8), np.zeros((4, 2)), np.zeros((2, 2, 2))]:
        with pytest.raises(ValueError, match=r"\(2, 4\)"):
            v.step(bad)


@pytest.mark.parametrize("wind", ["1e300,x", "1e9,x", "0.6,x", "0.3,z", {"Constant": [0, 0, -0.4]},
                                  {"Random": {"seed": 0, "period": 1.0, "max": [0.5, 0.5, 0], "duty": 1.0}}])
def test_a_wind_the_vehicle_cannot_fly_against_is_refused_with_the_range(wind):
    with pytest.raises(ValueError, match=r"more than the vehicle can fly against.*at most 0.533 N sideways"):
        marq.make("dist-err", wind=wind)


def test_the_flyable_winds_and_points_are_taken_and_the_arena_is_not_left():
    for wind in ["0.5,x", "0.25,z", "0.15,xyz", "paper-training"]:
        marq.make("dist-err", wind=wind)
    with pytest.raises(ValueError, match="outside the arena"):
        marq.make("dist-err", start=[1e9, 0, 0])
    with pytest.raises(ValueError, match="not a finite number"):
        marq.make("dist-err", goal=[0, 0, float("nan")])
    with pytest.raises(ValueError, match="task.max_wind_n"):
        marq.make("ser", profile="flight", task={"max_wind_n": 1e9})
    # Flown out of the arena (20 m): the episode ends there, in the paper's profile too.
    env = marq.make("dist", start=[19.9, 0, 0], goal=[19.9, 0, 1])
    env.reset(seed=0)
    for t in range(102):
        obs, r, te, tr, info = env.step(np.array([1, 0, 0, 1], np.float32))
        assert np.isfinite(obs).all() and np.isfinite(r)
        if te or tr:
            break
    assert te and info["end"] == "out-of-arena", info
    assert np.hypot(*info["position"][:2]) > 20


def test_rgb_array_frames_show_the_flight_and_record_video_writes_it(tmp_path):
    env = gym.make("marq/Flight-v0", render_mode="rgb_array")
    obs, _ = env.reset(seed=0)
    first = env.render()
    assert first.shape == (360, 480, 3) and first.dtype == np.uint8
    green = (first[..., 1] > 150) & (first[..., 0] < 100) & (first[..., 2] < 130)
    assert green.sum() > 20, "the goal is in view"
    for _ in range(4):
        env.step(env.action_space.sample())
    later = env.render()
    orange = (later[..., 0] > 200) & (later[..., 1] > 100) & (later[..., 1] < 170) & (later[..., 2] < 60)
    assert orange.sum() > 20, "the path flown is drawn"
    assert not np.array_equal(first, later)
    np.testing.assert_array_equal(later, env.render())
    t0 = time.perf_counter()
    for _ in range(20):
        env.render()
    print(f"rgb_array: {(time.perf_counter() - t0) / 20 * 1e3:.1f} ms a 480 × 360 frame")
    small = marq.make("dist-err", render_mode="rgb_array", render_size=(160, 120))
    small.reset(seed=0)
    assert small.render().shape == (120, 160, 3)

    from gymnasium.wrappers import RecordVideo

    rec = RecordVideo(gym.make("marq/Flight-v0", render_mode="rgb_array"), str(tmp_path / "video"),
                      episode_trigger=lambda k: k == 0, disable_logger=True)
    rec.reset(seed=1)
    for _ in range(10):
        rec.step(rec.action_space.sample())
    rec.close()
    videos = list((tmp_path / "video").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 10_000


def test_human_mode_says_what_it_needs():
    env = marq.make("dist", render_mode="human")
    display = {k: os.environ.pop(k, None) for k in ("DISPLAY", "WAYLAND_DISPLAY")}
    try:
        try:
            import pygame  # noqa: F401
        except ImportError:
            with pytest.raises(gym.error.DependencyNotInstalled, match=r'pip install "marq\[human\]"'):
                env.reset(seed=0)
        else:
            with pytest.raises(RuntimeError, match="needs a display"):
                env.reset(seed=0)
    finally:
        for k, v in display.items():
            if v is not None:
                os.environ[k] = v
    with pytest.raises(ValueError, match="render_mode"):
        marq.make("dist", render_mode="ansi")


def test_a_shipped_model_loads_acts_as_the_autopilot_and_evaluates(tmp_path):
    model = marq.load(MODELS / "dist-err")
    assert model.agent == "dist-err" and model.obs_dim == 15
    env = model.make_env()
    obs, _ = env.reset(seed=0)
    a, state = model.predict(obs)
    assert a.shape == (4,) and state is None and np.all(np.abs(a) <= 1)
    batch, _ = model.predict(np.stack([obs, obs]))
    np.testing.assert_array_equal(batch[0], a)
    model.seed(0)
    noisy, _ = model.predict(obs, deterministic=False)
    assert not np.array_equal(noisy, a)
    # The paper's evaluation case: from (2, 0, 0) under 0.075 N on every axis, it gets there.
    r = marq.evaluate(model, episodes=2, wind="0.075,xyz", start=[2, 0, 0], video=tmp_path / "flight.gif")
    assert r["episodes"] == 2 and len(r["returns"]) == 2 and r["lengths"] == [102, 102]
    assert r["mean_final_distance"] < 0.3 and r["ends"] == {"time-limit": 2}
    assert (tmp_path / "flight.gif").stat().st_size > 10_000
    # On a registered id, by path; the same episode gives the same return.
    again = marq.evaluate(MODELS / "dist-err", "marq/DistErr-v0", episodes=1, wind="0.075,xyz", start=[2, 0, 0])
    assert again["returns"] == r["returns"][:1]
    # The recurrent agent keeps its memory through the state it hands back.
    lstm = marq.load(MODELS / "lstm")
    assert lstm.recurrent
    e = lstm.make_env()
    obs, _ = e.reset(seed=0)
    a1, s1 = lstm.predict(obs)
    a2, _ = lstm.predict(obs, s1)
    a3, _ = lstm.predict(obs)
    np.testing.assert_array_equal(a1, a3)
    assert not np.array_equal(a1, a2)
    with pytest.raises(ValueError, match="observes 15 entries"):
        marq.evaluate(model, "marq/Flight-v0", episodes=1)
    with pytest.raises(ValueError, match="not a marq model directory"):
        marq.load(tmp_path)


TRAIN_SCRIPT = """
import sys, marq
try:
    marq.train(sys.argv[1], "dist", steps=10_000_000, envs=2, ppo={"n_steps": 256})
except KeyboardInterrupt as e:
    print("STOPPED", e, flush=True)
    sys.exit(7)
"""


def test_ctrl_c_stops_training_at_the_next_update_with_the_model_saved(tmp_path):
    out = tmp_path / "run"
    # As in a terminal, SIGINT starts at its default disposition: a test run started in the
    # background inherits it ignored, and Python then installs no KeyboardInterrupt handler.
    p = subprocess.Popen([sys.executable, "-c", TRAIN_SCRIPT, str(out)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, cwd=tmp_path,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        progress = Path(str(out) + ".partial") / "progress.csv"
        wait_until(lambda: progress.exists() and len(progress.read_text().splitlines()) >= 3, 120,
                   "two updates of the run")
        rows_at_signal = len(progress.read_text().splitlines()) - 1
        t0 = time.monotonic()
        p.send_signal(signal.SIGINT)
        stdout, stderr = p.communicate(timeout=120)
        took = time.monotonic() - t0
    finally:
        if p.poll() is None:
            p.kill()
    print(f"SIGINT to return: {took:.2f} s")
    assert p.returncode == 7, stderr
    assert "STOPPED" in stdout and "resume=True" in stdout
    card = json.loads((out / "card.json").read_text())
    # Stopped after the update under way: one rollout (2 envs × 256 steps) past those logged.
    assert rows_at_signal * 512 <= card["steps"] <= (rows_at_signal + 2) * 512
    assert card["training"]["steps"] == 10_000_000
    model = marq.load(out)
    obs, _ = model.make_env().reset(seed=0)
    assert model.predict(obs)[0].shape == (4,)
    # It resumes where it stopped; a fresh run into the same directory is refused.
    with pytest.raises(RuntimeError, match="already holds a trained model.*--resume"):
        marq.train(out, "dist", steps=4096, envs=2, ppo={"n_steps": 256})
    r = marq.train(out, "dist", steps=card["steps"] + 512, envs=2, ppo={"n_steps": 256}, resume=True)
    assert r["steps"] == card["steps"] + 512 and not r["stopped"]
    assert not Path(str(out) + ".partial").exists()


def test_a_finished_model_is_not_overwritten_unless_asked(tmp_path):
    run = dict(agent="dist", steps=512, envs=2, ppo={"n_steps": 256})
    marq.train(tmp_path / "m", **run)
    before = (tmp_path / "m" / "model.safetensors").read_bytes()
    with pytest.raises(RuntimeError, match="already holds a trained model; replace it with --force"):
        marq.train(tmp_path / "m", **dict(run, seed=1))
    assert (tmp_path / "m" / "model.safetensors").read_bytes() == before
    marq.train(tmp_path / "m", overwrite=True, **dict(run, seed=1))
    assert (tmp_path / "m" / "model.safetensors").read_bytes() != before
    cli = [str(RELEASE / "policy"), "train", "--agent", "dist", "--steps", "512", "--envs", "2",
           "--set", "ppo.n_steps=256", "--out", str(tmp_path / "m"), "--quiet"]
    r = subprocess.run(cli, capture_output=True, text=True, timeout=120)
    assert r.returncode == 1 and "--force" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert subprocess.run(cli + ["--force"], capture_output=True, timeout=120).returncode == 0


def test_progress_without_a_terminal_is_a_line_every_twentieth_of_the_run(tmp_path):
    code = f"import marq; marq.train({str(tmp_path / 'p')!r}, 'dist', steps=10240, envs=2, ppo={{'n_steps': 256}}, progress=True)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if "steps/s" in ln]
    assert len(lines) == 20 and lines[-1].startswith("10240/10240 steps (100%)"), r.stderr


def test_missing_optional_dependencies_say_what_to_install():
    for module, needs in [("stable_baselines3", "marq[sb3]")]:
        try:
            __import__(module)
        except ImportError:
            r = subprocess.run([sys.executable, "-c", "import marq.sb3"], capture_output=True, text=True)
            assert r.returncode == 1 and f'pip install "{needs}"' in r.stderr
        else:
            pytest.skip(f"{module} is installed here")


USER_SCRIPT = """
import gymnasium as gym
import numpy as np
import marq

env: marq.MarqEnv = marq.make("dist-err", wind="0.05,x", render_mode="rgb_array")
obs, info = env.reset(seed=0)
obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
frame = env.render()
model: marq.MarqModel = marq.load("models/dist-err")
action, state = model.predict(obs, deterministic=True)
report = marq.evaluate(model, episodes=1)
mean: float = report["mean_return"]
vec = marq.make_vec("ser", num_envs=4, profile="flight")
batch, infos = vec.reset(seed=1)
settings: dict[str, object] = marq.resolve(marq.run_settings("ser", lam=30))
version: str = marq.__version__
ids: tuple[str, ...] = marq.IDS
native: marq._marq.Env = marq._marq.Env('{"agent": "dist"}')
"""


def test_mypy_strict_passes_on_a_user_script_against_the_stubs(tmp_path):
    script = tmp_path / "user.py"
    script.write_text(USER_SCRIPT)
    r = subprocess.run([sys.executable, "-m", "mypy", "--strict", "--no-incremental", str(script)],
                       capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    # And it finds a mistake against them.
    script.write_text(USER_SCRIPT + "wrong: int = marq._marq.Env('{}').obs_names\n")
    r = subprocess.run([sys.executable, "-m", "mypy", "--strict", "--no-incremental", str(script)],
                       capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert r.returncode == 1 and "list[str]" in r.stdout


def test_the_package_is_typed_versioned_and_one_abi3_build():
    pkg = Path(marq.__file__).parent
    assert (pkg / "py.typed").exists() and (pkg / "_marq.pyi").exists()
    assert marq.__version__ == marq._marq.__version__ and marq.__version__.count(".") == 2
    assert marq._marq.__file__.endswith(".abi3.so"), marq._marq.__file__
    from importlib.metadata import metadata

    meta = metadata("marq")
    assert meta["Requires-Python"] == ">=3.9"
    assert "installed beside the package" in (meta["Description"] or meta.get_payload())
    assert set(meta.get_all("Provides-Extra")) == {"sb3", "ray", "human", "video"}


def curve_rows(path: Path, n: int) -> list[list[str]]:
    """The first rows of a curve.csv without what depends on the machine (wall time, fps)."""
    return [row.split(",")[:1] + row.split(",")[2:-1] for row in path.read_text().splitlines()[1:n + 1]]


@pytest.mark.parametrize("model", ["ser", "ser-array/w0.25", "lstm"])
def test_a_shipped_card_retrains_its_model(model, tmp_path):
    """`policy train --config CARD` is the card's run: cut to its first rollouts, it logs the
    shipped run's first rows to the digit (the multi-objective models' cards predate recorded
    settings: they stand for their run on the agent's defaults)."""
    card = MODELS / model / "card.json"
    out = tmp_path / "again"
    r = subprocess.run([str(RELEASE / "policy"), "train", "--config", str(card), "--steps", "4096",
                        "--out", str(out), "--quiet"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    n = 1 if model == "lstm" else 2
    assert curve_rows(out / "curve.csv", n) == curve_rows(MODELS / model / "curve.csv", n)


def test_a_card_that_cannot_retrain_says_why_in_one_line(tmp_path):
    for card, why in [("flight", "annealed the learning rate"), ("dynamics", "learned dynamics model")]:
        path = MODELS / card / "card.json"
        if card == "flight" and "training" in json.loads(path.read_text()):
            continue  # retrained since with its settings recorded
        r = subprocess.run([str(RELEASE / "policy"), "train", "--config", str(path), "--out", str(tmp_path / card)],
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 2 and why in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_python_m_marq_fly_flies_a_model_and_writes_a_video(tmp_path):
    video = tmp_path / "flight.mp4"
    r = subprocess.run([sys.executable, "-m", "marq.fly", str(MODELS / "flight"), "--episodes", "2",
                        "--set", "preference=0.5", "--video", str(video), "--json"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    assert report["episodes"] == 2 and sum(report["ends"].values()) == 2
    assert video.stat().st_size > 10_000
    r = subprocess.run([sys.executable, "-m", "marq.fly", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.startswith("error: ") and "Traceback" not in r.stderr


def test_ctrl_c_stops_policy_train_with_the_model_saved_and_exit_130(tmp_path):
    out = tmp_path / "cli"
    p = subprocess.Popen([str(RELEASE / "policy"), "train", "--agent", "dist", "--steps", "10000000", "--envs", "2",
                          "--set", "ppo.n_steps=256", "--out", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        progress = Path(str(out) + ".partial") / "progress.csv"
        wait_until(lambda: progress.exists() and len(progress.read_text().splitlines()) >= 3, 120,
                   "two updates of the run")
        p.send_signal(signal.SIGINT)
        _, stderr = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130, stderr
    assert "stopped after" in stderr and "--resume" in stderr
    assert marq.load(out).card["steps"] < 10_000_000
    r = subprocess.run([str(RELEASE / "policy"), "train", "--agent", "dist", "--steps", "10000000", "--envs", "2",
                        "--set", "ppo.n_steps=256", "--out", str(out)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and "--resume" in r.stderr
