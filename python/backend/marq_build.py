"""The marq package's build backend: maturin (the pinned one, as `requires` says), with marq's
commands built first. `pip install ./python` then installs `policy`, `sil`, `sim` and `autopilot`
as the real executables into the environment's bin directory (the wheel's `scripts`), beside
the Python package, so they work with no cargo on PATH afterwards and behave as they do built
by cargo (signals, exit codes, `sil` finding `sim` and `autopilot` next to itself).

They are built with `cargo build --release` in the workspace's target directory (or
CARGO_TARGET_DIR), where the package's own build then reuses most of what they compiled."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any, Optional

import maturin
from maturin import (  # noqa: F401  (the hooks this backend takes from maturin unchanged)
    get_requires_for_build_editable,
    get_requires_for_build_sdist,
    get_requires_for_build_wheel,
)

PACKAGE_DIR = Path(__file__).resolve().parents[1]
#: command → the crate that builds it.
COMMANDS = {"policy": "policy", "sil": "marq-sil", "sim": "sim", "autopilot": "autopilot"}
SCRIPTS = PACKAGE_DIR / "marq.data" / "scripts"


def _target_dir() -> Path:
    if os.environ.get("CARGO_TARGET_DIR"):
        return Path(os.environ["CARGO_TARGET_DIR"])
    out = subprocess.run(["cargo", "metadata", "--format-version", "1", "--no-deps"], cwd=PACKAGE_DIR,
                         capture_output=True, text=True, check=True).stdout
    import json

    return Path(json.loads(out)["target_directory"])


def build_commands() -> None:
    """Builds the commands and puts them where the wheel's scripts come from. The native module
    is built in the same cargo run, with the features maturin builds it with: cargo then resolves
    the shared crates' features as maturin's own run does, so maturin reuses every one of them
    instead of compiling the tree a second time with other hashes."""
    cmd = ["cargo", "build", "--release", "-p", "marq-python", "--features", "marq-python/extension-module"]
    for crate in COMMANDS.values():
        cmd += ["-p", crate]
    print(f"marq: building the commands: {' '.join(cmd)}", file=sys.stderr, flush=True)
    # Cargo's progress goes to stderr, which pip shows with -v; stdout would corrupt nothing but
    # is kept off pip's own output.
    # maturin hands pyo3 the interpreter's configuration in a file it writes into the target
    # directory; with the same file (from an earlier build) pyo3 builds the same here, and maturin
    # reuses it (else only pyo3, numpy and the module are built twice, not the shared tree).
    target = _target_dir()
    env = dict(os.environ)
    configs = sorted((target / "maturin").glob(f"pyo3-config-*-{sys.version_info[0]}.{sys.version_info[1]}-abi3.txt"))
    if configs:
        env["PYO3_CONFIG_FILE"] = str(configs[-1])
    subprocess.run(cmd, cwd=PACKAGE_DIR, check=True, stdout=sys.stderr, env=env)
    release = target / "release"
    shutil.rmtree(SCRIPTS, ignore_errors=True)
    SCRIPTS.mkdir(parents=True)
    for name in COMMANDS:
        exe = name + (".exe" if os.name == "nt" else "")
        shutil.copy2(release / exe, SCRIPTS / exe)


def _data_dir() -> None:
    # maturin reads the data directory's listing for the metadata too: it must exist.
    SCRIPTS.mkdir(parents=True, exist_ok=True)


def prepare_metadata_for_build_wheel(metadata_directory: str,
                                     config_settings: Optional[dict[str, Any]] = None) -> str:
    _data_dir()
    return maturin.prepare_metadata_for_build_wheel(metadata_directory, config_settings)


def prepare_metadata_for_build_editable(metadata_directory: str,
                                        config_settings: Optional[dict[str, Any]] = None) -> str:
    _data_dir()
    return maturin.prepare_metadata_for_build_editable(metadata_directory, config_settings)


def build_sdist(sdist_directory: str, config_settings: Optional[dict[str, Any]] = None) -> str:
    _data_dir()
    return maturin.build_sdist(sdist_directory, config_settings)


def build_wheel(wheel_directory: str, config_settings: Optional[dict[str, Any]] = None,
                metadata_directory: Optional[str] = None) -> str:
    build_commands()
    return maturin.build_wheel(wheel_directory, config_settings, metadata_directory)


def build_editable(wheel_directory: str, config_settings: Optional[dict[str, Any]] = None,
                   metadata_directory: Optional[str] = None) -> str:
    build_commands()
    return maturin.build_editable(wheel_directory, config_settings, metadata_directory)
