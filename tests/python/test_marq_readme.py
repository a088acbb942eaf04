"""The README's promise, from pip alone: the package built as pip builds it (its own backend,
maturin fetched by pip) into one wheel for every CPython >= 3.9, installed into a fresh venv,
and then, with no cargo on PATH, the README's Python example runs as written, the installed
commands work (`policy --help`, `policy sweep` of a small sweep file), and a shipped model loads
and evaluates.

Costs about 60 s (a venv, gymnasium and numpy from PyPI, the build reusing the target dir)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time
import venv

from conftest import ROOT


def readme_example() -> str:
    text = (ROOT / "README.md").read_text()
    m = re.search(r"<!-- python-example[^>]*-->\s*```python\n(.*?)```", text, re.S)
    assert m, "README.md has the Python example after its python-example marker"
    return m.group(1)


SWEEP = """
out = "swept"
[base]
steps = 512
envs = 2
[grid]
agent = ["dist"]
ppo.n_steps = [256]
"""

EVALUATE = """
import marq
model = marq.load({model!r})
r = marq.evaluate(model, episodes=2, wind="0.075,xyz", start=[2, 0, 0])
print(model.agent, r["lengths"], round(r["mean_final_distance"], 3), marq.__version__)
"""


def test_a_fresh_venv_gets_everything_from_pip_alone(tmp_path):
    # The versions CI pins (pip applies PIP_CONSTRAINT to the isolated build environment too,
    # so maturin is the pinned one).
    pins = tmp_path / "pins.txt"
    pins.write_text("maturin==1.16.0\ngymnasium==1.4.0\nnumpy==2.3.5\n")
    pip_env = dict(os.environ, PIP_CONSTRAINT=str(pins))
    wheels = tmp_path / "wheels"
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--disable-pip-version-check", "--no-deps",
                        "-w", str(wheels), str(ROOT / "python")],
                       capture_output=True, text=True, timeout=1800, env=pip_env)
    assert r.returncode == 0, r.stderr[-3000:]
    print(f"pip wheel ./python: {time.monotonic() - t0:.0f} s (a warm target dir)")
    (wheel,) = wheels.glob("*.whl")
    assert re.fullmatch(r"marq-[0-9.]+-cp39-abi3-\w+\.whl", wheel.name), wheel.name

    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=True)
    bin_dir = env_dir / "bin"
    r = subprocess.run([str(bin_dir / "python"), "-m", "pip", "install", "--quiet", "--disable-pip-version-check",
                        str(wheel)], capture_output=True, text=True, timeout=900, env=pip_env)
    assert r.returncode == 0, r.stderr[-3000:]

    # From here on no Rust toolchain: the venv and the system's own directories only.
    path = os.pathsep.join([str(bin_dir), "/usr/bin", "/bin"])
    assert shutil.which("cargo", path=path) is None
    user = dict({k: v for k, v in os.environ.items() if not k.startswith(("CARGO", "RUSTUP"))}, PATH=path)

    def run(argv, cwd=tmp_path, timeout=300):
        return subprocess.run(argv, capture_output=True, text=True, timeout=timeout, cwd=cwd, env=user)

    (tmp_path / "example.py").write_text(readme_example())
    r = run(["python", "example.py"])
    assert r.returncode == 0, r.stderr[-3000:]
    lines = r.stdout.strip().splitlines()
    assert len(lines) == 3, r.stdout
    assert (tmp_path / "runs" / "py" / "dist-err" / "card.json").exists()
    assert float(lines[1]) < 0 and float(lines[2]) < 0, "returns: sums of negative squared distances"

    for command in ["policy", "sil", "sim", "autopilot"]:
        exe = shutil.which(command, path=path)
        assert exe and exe.startswith(str(bin_dir)), command
        r = run([command, "--help"])
        assert r.returncode == 0 and "Usage" in r.stdout, (command, r.stderr)
    (tmp_path / "tiny.toml").write_text(SWEEP)
    r = run(["policy", "sweep", "tiny.toml", "--jobs", "1"])
    assert r.returncode == 0, r.stderr[-3000:]
    assert (tmp_path / "swept" / "n_steps256" / "dist" / "card.json").exists(), r.stdout
    # A bad sweep file is one line, as from cargo's binary.
    (tmp_path / "bad.toml").write_text("[grid]\nagent = []\n")
    r = run(["policy", "sweep", "bad.toml"])
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr

    (tmp_path / "evaluate.py").write_text(EVALUATE.format(model=str(ROOT / "models" / "dist-err")))
    r = run(["python", "evaluate.py"])
    assert r.returncode == 0, r.stderr[-3000:]
    agent, rest = r.stdout.split(" ", 1)
    assert agent == "dist-err" and rest.startswith("[102, 102]"), r.stdout
    assert sys.executable != str(bin_dir / "python")
