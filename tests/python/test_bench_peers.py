"""The peer benchmark's report: its table and the README block it writes (no peers are run)."""

import importlib.util
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
spec = importlib.util.spec_from_file_location("bench_peers", ROOT / "scripts" / "bench-peers.py")
bench_peers = importlib.util.module_from_spec(spec)
spec.loader.exec_module(bench_peers)


def report():
    marq = {"physics_steps_per_s": 1e7, "batch_physics_steps_per_s": 5e7, "actions_per_s_full": 2e4,
            "batch_actions_per_s_1_thread": 6e4, "batch_actions_per_s": 1.1e5, "threads": 2}
    peers = {"pyb_env_steps_per_s": 3e4, "dyn_env_steps_per_s": 1e4, "pyb_step_simulation_per_s": 4e4,
             "pyb_dsl_pid_actions_per_s": 25.0, "pyb_dsl_pid_action_ms": 40.0}
    return {"date": "2026-12-21 12:00 UTC", "machine": {"cpu": "Test CPU", "cores": 2},
            "marq": marq, "peers": peers}


def test_the_table_gives_each_figure_and_its_ratio():
    lines = bench_peers.table(report(), (0.5,), (1.5,))
    assert lines[0].startswith("peer benchmark, 2026-12-21 12:00 UTC, Test CPU (2 cores)")
    assert "| physics steps/s: marq scalar vs gym-pybullet-drones DYN (env.step) | 10,000,000 | 10,000.0 | 1,000× |" in lines
    assert any("2 threads" in l and "4,400×" in l for l in lines)
    assert lines[-1] == "one PyBullet + DSL PID action: 40.0 ms; one marq action: 50 µs scalar, 16.7 µs batched"


def test_the_readme_block_is_replaced_and_the_rest_kept():
    text = f"intro\n{bench_peers.START}\nold table\n{bench_peers.END}\noutro\n"
    new = bench_peers.splice(text, "new table")
    assert new == f"intro\n{bench_peers.START}\nnew table\n{bench_peers.END}\noutro\n"
    assert bench_peers.splice(new, "new table") == new


def test_a_readme_without_the_markers_is_refused():
    with pytest.raises(ValueError, match="peer-benchmark"):
        bench_peers.splice("no markers here", "table")


def test_the_shipped_readme_holds_a_table_the_script_wrote():
    text = (ROOT / "README.md").read_text()
    assert text.count(bench_peers.START) == 1 and text.count(bench_peers.END) == 1
    block = text[text.index(bench_peers.START) + len(bench_peers.START):text.index(bench_peers.END)]
    lines = block.strip().splitlines()
    assert lines[0].startswith("peer benchmark, 20"), "the first line names the date and machine"
    assert "| what | marq | peer | marq / peer |" in lines
    assert len([l for l in lines if l.startswith("| ") and l.endswith("× |")]) == 7
