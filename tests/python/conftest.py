"""Fixtures for the pymavlink end-to-end tests: free ports, running the gcs-scripts as subprocesses,
a fake vehicle, and the real `sim` + `autopilot` binaries from target/release.

Every process a test starts is registered with a finaliser that stops it (SIGTERM to its process
group, then SIGKILL), so no test leaves anything running; every wait is bounded.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPTS = ROOT / "gcs-scripts"
# Where cargo put the release binaries (CARGO_TARGET_DIR moves them, as cargo does).
RELEASE = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target")) / "release"
sys.path.insert(0, str(SCRIPTS))
sys.path.insert(0, str(Path(__file__).resolve().parent))

_reserved: set[int] = set()


def free_udp_port() -> int:
    """A UDP port nobody on loopback holds now (and that this session has not handed out before)."""
    for _ in range(100):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        if port not in _reserved:
            _reserved.add(port)
            return port
    raise RuntimeError("no free UDP port")


@pytest.fixture
def port() -> int:
    return free_udp_port()


def run_script(name: str, *args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    """Run gcs-scripts/NAME with the test's Python; bounded by `timeout` (a hang fails the test)."""
    try:
        return subprocess.run([sys.executable, str(SCRIPTS / name), *map(str, args)],
                              capture_output=True, text=True, timeout=timeout, cwd=ROOT)
    except subprocess.TimeoutExpired as e:
        pytest.fail(f"{name} {' '.join(map(str, args))} did not finish within {timeout} s; "
                    f"stdout {e.stdout!r} stderr {e.stderr!r}")


def one_line_error(r: subprocess.CompletedProcess) -> str:
    """Assert `r` failed the documented way: non-zero exit, exactly one line on stderr, no traceback."""
    assert r.returncode != 0, f"expected failure, got 0; stdout {r.stdout!r}"
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert "Traceback" not in r.stderr, r.stderr
    assert len(lines) == 1, f"expected one stderr line, got {r.stderr!r}"
    assert ": error: " in lines[0], lines[0]
    return lines[0]


class Procs:
    """Processes started by one test, stopped in reverse order by the finaliser."""

    def __init__(self, tmp: Path):
        self.tmp = tmp
        self.procs: list[tuple[str, subprocess.Popen, Path]] = []

    def start(self, name: str, argv: list[str], **kw) -> subprocess.Popen:
        log = self.tmp / f"{name}.log"
        f = open(log, "wb")
        try:
            # A new session: the finaliser signals the whole group, children included; stdin is a
            # pipe so a binary that follows its parent's stdin exits even if pytest is SIGKILLed.
            p = subprocess.Popen(argv, stdout=f, stderr=subprocess.STDOUT, stdin=subprocess.PIPE,
                                 start_new_session=True, cwd=ROOT, **kw)
        finally:
            f.close()
        self.procs.append((name, p, log))
        return p

    def adopt(self, name: str, p: subprocess.Popen) -> subprocess.Popen:
        """Stop a process started elsewhere (e.g. with its output piped) with the others."""
        self.procs.append((name, p, self.tmp / f"{name}.piped"))
        return p

    def script(self, name: str, *args: str) -> subprocess.Popen:
        return self.start(Path(name).stem, [sys.executable, "-u", str(SCRIPTS / name), *map(str, args)])

    def log(self, name: str) -> str:
        for n, _, path in self.procs:
            if n == name and path.exists():
                return path.read_text(errors="replace")
        return ""

    def logs(self) -> str:
        out = []
        for n, p, path in self.procs:
            text = path.read_text(errors="replace")[-3000:] if path.exists() else "(output piped)"
            out.append(f"--- {n} (exit {p.poll()}) ---\n{text}")
        return "\n".join(out)

    @staticmethod
    def stop(p: subprocess.Popen, grace: float = 5.0) -> int:
        """SIGTERM the process group, wait up to `grace` s, then SIGKILL. Returns the exit code."""
        if p.poll() is None:
            try:
                os.killpg(p.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
            try:
                p.wait(timeout=grace)
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                p.wait(timeout=5)
        if p.stdin:
            try:
                p.stdin.close()
            except OSError:
                pass
        return p.returncode

    def stop_all(self) -> None:
        for _, p, _ in reversed(self.procs):
            self.stop(p)


@pytest.fixture
def procs(tmp_path):
    ps = Procs(tmp_path)
    yield ps
    ps.stop_all()


def wait_until(cond, timeout: float, what: str, poll: float = 0.05):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        v = cond()
        if v:
            return v
        time.sleep(poll)
    pytest.fail(f"timed out after {timeout} s waiting for {what}")
