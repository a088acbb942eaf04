"""Sweeps from Python. A sweep file (see `policy sweep --help`: out, jobs, [base] run, [grid] of
values, [slurm]) expands in Rust into trials, each a run and the model directory it trains into
(OUT[/VARIANT]/AGENT[-seedN], which `policy eval --models` reads as it is). Here they run:

- on this machine, `jobs` at a time, each in its own process with its share of the cores
  (`run_local`, or the `policy sweep FILE --jobs N` binary);
- on a Ray cluster as Ray Tune trials, one CPU-bundle each, reporting every SB3-named progress
  row (`rollout/ep_rew_mean`, `time/fps`, …) as they train (`run_ray`; needs `pip install
  "marq[ray]"`). OUT must be a filesystem the cluster's nodes share (as on a Slurm cluster); Ray
  keeps its own records in OUT/ray.

Slurm arrays come from the binary: `policy sweep FILE --slurm sweep.sbatch`.

    python -m marq.sweep sweep.toml --jobs 2
    python -m marq.sweep sweep.toml --ray           # the Ray cluster this node is in, else a local one
    python -m marq.sweep sweep.toml --ray auto      # the cluster this node is in (an error if none)
    python -m marq.sweep sweep.toml --ray HOST:PORT # or ray://HEAD:10001
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import threading
import time
from pathlib import Path
from typing import Any, Optional, Union

from . import _marq

PathLike = Union[str, "os.PathLike[str]"]


class NoRayCluster(RuntimeError):
    """`--ray ADDRESS` named a cluster that is not there."""


def trials(path: PathLike) -> dict[str, Any]:
    """{out, jobs, trials: [{index, name, model_dir, run}]}; a bad sweep file raises ValueError."""
    listing: dict[str, Any] = json.loads(_marq.sweep_trials(os.fspath(path)))
    return listing


def run_trial(path: PathLike, index: int, force: bool = False) -> Optional[dict[str, Any]]:
    """Trains trial `index` in this process (None: its model was already there). Ctrl-C stops it
    after the current update, saving what it has (running the trial again resumes it)."""
    r = _marq.sweep_trial(os.fspath(path), int(index), force)
    if r is None:
        return None
    report: dict[str, Any] = json.loads(r)
    if report.get("stopped"):
        raise KeyboardInterrupt(f"trial {index} stopped after {report['steps']} steps; running it again resumes it")
    return report


def _card(model_dir: str) -> Optional[dict[str, Any]]:
    try:
        return json.loads((Path(model_dir) / "card.json").read_text())
    except (OSError, ValueError):
        return None


def _outcome(t: dict[str, Any], status: str, error: Optional[str] = None) -> dict[str, Any]:
    card = _card(t["model_dir"])
    return {
        "index": t["index"],
        "model_dir": t["model_dir"],
        "status": status,
        "steps": card and card.get("steps"),
        "final_mean_return": card and card.get("final_mean_return"),
        "error": error,
    }


def _threads(n: int) -> None:
    # Before the first call into Rust in this process: rayon sizes its pool once.
    os.environ["RAYON_NUM_THREADS"] = str(max(1, n))


def _local_trial(path: str, index: int, force: bool, threads: int) -> Optional[dict[str, Any]]:
    _threads(threads)
    return run_trial(path, index, force)


def run_local(path: PathLike, jobs: Optional[int] = None, force: bool = False) -> list[dict[str, Any]]:
    """Every trial on this machine, `jobs` processes at once (default: the file's `jobs`, else 1)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    s = trials(path)
    jobs = max(1, jobs or s["jobs"] or 1)
    threads = max(1, (os.cpu_count() or 1) // jobs)
    outcomes = {}
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
        futures = {pool.submit(_local_trial, str(path), t["index"], force, threads): t for t in s["trials"]}
        for f, t in futures.items():
            try:
                status = "skipped" if f.result() is None else "trained"
                outcomes[t["index"]] = _outcome(t, status)
            except KeyboardInterrupt as e:
                outcomes[t["index"]] = _outcome(t, "stopped", str(e))
            except Exception as e:  # the trial's own error, kept beside the others
                outcomes[t["index"]] = _outcome(t, "failed", str(e))
    return [outcomes[k] for k in sorted(outcomes)]


def _progress_rows(path: Path, seen: int) -> tuple[list[dict[str, str]], int]:
    try:
        with path.open() as f:
            rows = list(csv.DictReader(f))
    except OSError:
        return [], seen
    return rows[seen:], len(rows)


def _metrics(row: dict[str, str]) -> dict[str, float]:
    out = {}
    for k, v in row.items():
        if v not in ("", None):
            try:
                out[k] = float(v)
            except ValueError:
                pass
    return out


def _ray_trainable(config: dict) -> None:
    """One Ray Tune trial: trains its sweep trial in a thread and reports each iteration's
    progress.csv row as it lands."""
    from ray import tune

    _threads(config["cpus"])
    path, index, force = config["sweep"], config["trial"], config["force"]
    t = trials(path)["trials"][index]
    progress = Path(t["model_dir"] + ".partial") / _marq.PROGRESS_FILE
    result: dict = {}

    def work():
        try:
            result["report"] = run_trial(path, index, force)
        except Exception as e:
            result["error"] = e

    th = threading.Thread(target=work, daemon=True)
    th.start()
    seen = 0
    while th.is_alive():
        th.join(1.0)
        rows, seen = _progress_rows(progress, seen)
        for row in rows:
            tune.report(_metrics(row))
    # The rows written since the last look: the finished run moved its log to the model directory.
    done = Path(t["model_dir"]) / _marq.PROGRESS_FILE
    rows, seen = _progress_rows(done if done.exists() else progress, seen)
    for row in rows:
        tune.report(_metrics(row))
    if "error" in result:
        raise result["error"]
    card = _card(t["model_dir"]) or {}
    final = {
        "done": True,
        "skipped": result.get("report") is None,
        "time/total_timesteps": float(card.get("steps", 0)),
    }
    if card.get("final_mean_return") is not None:
        final["rollout/ep_rew_mean"] = float(card["final_mean_return"])
    tune.report(final)


def run_ray(path: PathLike, address: Optional[str] = None, cpus_per_trial: int = 1,
            force: bool = False) -> list[dict[str, Any]]:
    """Every trial as a Ray Tune trial on the cluster at `address`: "auto" the one this node
    belongs to (NoRayCluster if there is none), HOST:PORT or ray://HEAD:10001 that one, None the
    one this node belongs to if any, else a local Ray started here for the sweep."""
    try:
        import ray
        from ray import tune
    except ImportError as e:
        raise ImportError('sweeps on Ray need Ray Tune: pip install "marq[ray]"') from e

    s = trials(path)
    out = Path(s["out"])
    (out / "ray").mkdir(parents=True, exist_ok=True)
    started = not ray.is_initialized()
    if started:
        try:
            ray.init(address=address, include_dashboard=False, log_to_driver=False)
        except ConnectionError as e:
            where = "on this node" if address == "auto" else f"at {address}"
            raise NoRayCluster(
                f"no Ray cluster {where}: start one with `ray start --head`, give its address "
                "(--ray HOST:PORT), or run --ray with no address to start a local Ray for this sweep") from e
    try:
        tuner = tune.Tuner(
            tune.with_resources(_ray_trainable, {"cpu": cpus_per_trial}),
            param_space={
                "sweep": str(Path(path).resolve()),
                "trial": tune.grid_search([t["index"] for t in s["trials"]]),
                "force": force,
                "cpus": cpus_per_trial,
            },
            run_config=tune.RunConfig(
                name=Path(path).stem,
                storage_path=str((out / "ray").resolve()),
                verbose=0,
            ),
        )
        grid = tuner.fit()
        errors = {}
        for r in grid:
            if r.error is not None and r.config is not None:
                errors[r.config["trial"]] = str(r.error).strip().splitlines()[-1]
    finally:
        if started:
            ray.shutdown()
    return [
        _outcome(t, "failed", errors[t["index"]]) if t["index"] in errors
        else _outcome(t, "trained" if _card(t["model_dir"]) else "failed")
        for t in s["trials"]
    ]


def _table(outcomes: list[dict[str, Any]]) -> str:
    lines = [f"{'#':>4}  {'status':<8} {'steps':>9} {'return':>9}  model"]
    for o in outcomes:
        ret = "-" if o["final_mean_return"] is None else f"{o['final_mean_return']:.3f}"
        lines.append(f"{o['index']:>4}  {o['status']:<8} {o['steps'] or '-':>9} {ret:>9}  {o['model_dir']}")
        if o["error"]:
            lines.append(f"      {o['error']}")
    return "\n".join(lines)


def main(argv: Optional[list[str]] = None) -> int:
    p = argparse.ArgumentParser(prog="python -m marq.sweep", description="Run a marq sweep file here or on Ray.")
    p.add_argument("file", help="the sweep file (TOML or JSON), as `policy sweep` reads it")
    p.add_argument("--jobs", type=int, help="trials at once on this machine (default: the file's jobs, else 1)")
    p.add_argument("--ray", nargs="?", const="", metavar="ADDRESS",
                   help="run as Ray Tune trials: on the cluster at ADDRESS (auto: the one this node is in; "
                        "HOST:PORT or ray://HEAD:10001); with no ADDRESS the cluster this node is in, "
                        "else a local Ray started for the sweep")
    p.add_argument("--cpus-per-trial", type=int, default=1, help="CPUs each Ray trial takes (its trainer's threads)")
    p.add_argument("--list", action="store_true", help="list the trials and their model directories")
    p.add_argument("--force", action="store_true", help="retrain trials whose model is already there")
    p.add_argument("--json", action="store_true", help="print the outcomes as JSON")
    a = p.parse_args(argv)
    try:
        s = trials(a.file)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if a.list:
        for t in s["trials"]:
            print(f"{t['index']:>4}  {t['model_dir']}")
        return 0
    t0 = time.time()
    try:
        if a.ray is not None:
            outcomes = run_ray(a.file, a.ray or None, a.cpus_per_trial, a.force)
        else:
            outcomes = run_local(a.file, a.jobs, a.force)
    except (NoRayCluster, ImportError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(json.dumps(outcomes) if a.json else _table(outcomes))
    bad = sum(o["status"] == "failed" for o in outcomes)
    stopped = sum(o["status"] == "stopped" for o in outcomes)
    print(f"{len(outcomes)} trials in {time.time() - t0:.1f} s, {bad} failed, {stopped} stopped; "
          f"models under {s['out']}", file=sys.stderr)
    return 1 if bad else (130 if stopped else 0)


if __name__ == "__main__":
    sys.exit(main())
