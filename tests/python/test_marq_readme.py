"""The README's promise: a fresh venv, `pip install ./python` (the package's own build, maturin
fetched by pip), then the README's Python example runs as written.

Costs about 40 s (a venv, gymnasium and numpy from PyPI, the build reusing target/)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import venv

from conftest import ROOT


def readme_example() -> str:
    text = (ROOT / "README.md").read_text()
    m = re.search(r"<!-- python-example[^>]*-->\s*```python\n(.*?)```", text, re.S)
    assert m, "README.md has the Python example after its python-example marker"
    return m.group(1)


def test_a_fresh_venv_installs_the_package_and_runs_the_readme_example(tmp_path):
    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=True)
    py = env_dir / "bin" / "python"
    # The user's command, with the versions CI pins (pip applies PIP_CONSTRAINT to the isolated
    # build environment too, so maturin is the pinned one).
    pins = tmp_path / "pins.txt"
    pins.write_text("maturin==1.16.0\ngymnasium==1.4.0\nnumpy==2.3.5\n")
    r = subprocess.run([str(py), "-m", "pip", "install", "--quiet", "--disable-pip-version-check", str(ROOT / "python")],
                       capture_output=True, text=True, timeout=900, env=dict(os.environ, PIP_CONSTRAINT=str(pins)))
    assert r.returncode == 0, r.stderr[-3000:]
    (tmp_path / "example.py").write_text(readme_example())
    r = subprocess.run([str(py), "example.py"], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    lines = r.stdout.strip().splitlines()
    assert len(lines) == 2, r.stdout
    assert (tmp_path / "runs" / "py" / "dist-err" / "card.json").exists()
    assert float(lines[1]) < 0, "a return: the sum of negative squared distances"
    assert sys.executable != str(py)
