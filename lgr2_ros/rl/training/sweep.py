"""Sweeps: tasks x methods x seeds of the one training loop, run as Ray tasks.

Ray is the engine: each run is one ``@ray.remote`` task (``num_cpus=cpus_per_run``,
``max_retries``) that calls the ``Trainer`` into ``<out>/<task>/<method>/seed<N>/``, on a local
cluster this process starts (``ray.init(address="local")``) or on an existing one
(``ray.init(address=...)``, nodes joined with ``ray start``). There is no scheduler here: Ray
places the tasks, and retries one whose worker died.

A method is ``ALGO`` or ``ALGO:opt=val,opt2=val`` (the algorithm's ``cfg.extra`` options, YAML-typed);
its folder name is the spec with ``:`` and ``,`` as ``+`` (the layout of benchmarks/hier_compare.py).
Every run's config is the preset with these defaults under the sweep's overrides: ``total_steps`` =
the run's steps, one demonstration on the tasks whose ``TaskSpec.demonstration`` is set, an
evaluation every ``max(steps // 20, 1000)`` steps on 20 episodes, a checkpoint every
``max(steps // 10, 2000)`` steps.

Resume: a run is finished when its exported policy records at least its steps and its saved config
matches (up to the keys a resumed run may change); a finished run is skipped. Any other run is
handed to the Trainer, which resumes from ``checkpoint.pt`` when the folder has one, so rerunning
the same sweep finishes what an earlier one left, and a task Ray retries after its worker was
killed continues from the run's last checkpoint; rows of metrics.csv past that checkpoint are
dropped and written again, so no step appears twice. ``<out>/sweep.json`` lists every run with its
status, config, error and seconds, rewritten (atomically) as runs end.

The run folders must be one filesystem for the driver and every node (one machine, or a shared
mount at the same path on each): checkpoints, metrics and policies are written by whichever node
runs the task, and a run the driver cannot see the policy of is reported as failed.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import re
import signal
import socket
import sys
import tempfile
import time
from collections.abc import Collection, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import ray
import yaml
from tqdm import tqdm

from lgr2_ros.rl.algos.options import parse_options
from lgr2_ros.rl.algos.registry import ALGORITHMS, algorithm_class
from lgr2_ros.rl.core.config import PRESETS, Config, changed_keys, make_config, parse_overrides
from lgr2_ros.rl.training.metrics import MetricsLog
from lgr2_ros.rl.training.trainer import METRICS_CSV, RESUMABLE_CHANGES, bar_interval
from lgr2_ros.world.tasks import spec as task_spec

MANIFEST = "sweep.json"
STEPS_EVERY_S = 10.0  # how often the progress bar re-reads the runs' metrics.csv files
# Written by a run that killed its own worker for ``kill_once`` (fault injection for tests), so it
# does so once: the retried task, or a later sweep, finds the marker and trains on.
KILL_MARKER = ".killed_once"
GRID_KEYS = {"tasks", "algos", "seeds", "steps", "preset", "set", "runs"}
RUN_KEYS = {"task", "algo", "options", "seed", "steps", "preset", "set"}
_UNSAFE = re.compile(r"[^A-Za-z0-9._=+-]")


# ---- what a run is --------------------------------------------------------------------------------
def parse_method(method: str) -> tuple[str, dict]:
    """``lgr2`` or ``lgr2:k=5,rphi_on=reached`` -> (algorithm, cfg.extra options)."""
    algo, _, options = method.partition(":")
    if algo not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {algo!r} in {method!r}; choose from {sorted(ALGORITHMS)}")
    return algo, parse_overrides(options.split(",")) if options else {}


def method_dir(method: str) -> str:
    """The folder name of a method: ``lgr2:k=5,rphi_on=reached`` -> ``lgr2+k=5+rphi_on=reached``;
    any other character outside ``[A-Za-z0-9._=+-]`` becomes ``_`` and a short hash of the spec is
    appended, so two specs never share a folder."""
    name = method.replace(":", "+").replace(",", "+")
    safe = _UNSAFE.sub("_", name)
    if safe != name:
        safe = f"{safe}-{hashlib.sha256(method.encode()).hexdigest()[:8]}"
    return safe


def method_spec(algo: str, options: dict | None) -> str:
    """The spec string of an algorithm and its options (the grid file's mapping form)."""
    if not options:
        return algo

    def text(value: object) -> str:
        return yaml.safe_dump(value, default_flow_style=True, width=10**6).strip().removesuffix("...").strip()

    return f"{algo}:" + ",".join(f"{k}={text(v)}" for k, v in options.items())


def _merge(*layers: dict) -> dict:
    """Config overrides, a later layer winning; ``extra`` (algorithm options) is merged key by key."""
    out: dict = {}
    for layer in layers:
        extra = {**out.get("extra", {}), **(layer.get("extra") or {})}
        out |= layer
        if extra:
            out["extra"] = extra
    return out


@dataclass
class Run:
    task: str
    method: str
    seed: int
    steps: int
    preset: str = "cpu"
    overrides: dict = field(default_factory=dict)

    @property
    def algo(self) -> str:
        return parse_method(self.method)[0]

    @property
    def name(self) -> str:
        """``<task>/<method folder>/seed<N>``: the run's folder under the sweep's output."""
        return f"{self.task}/{method_dir(self.method)}/seed{self.seed}"

    def config(self) -> Config:
        options = parse_method(self.method)[1]
        steps = self.steps
        defaults = {
            "demo_episodes": 1 if task_spec(self.task).demonstration else 0,
            "eval_every_steps": max(steps // 20, 1000),
            "eval_episodes": 20,
            "checkpoint_every_steps": max(steps // 10, 2000),
        }
        values = _merge(defaults, self.overrides, {"extra": options})
        values["total_steps"] = steps
        return make_config(self.preset, values)

    def check(self) -> Config:
        """The run's config; a ValueError names what is wrong (task, algorithm, keys, options)."""
        task_spec(self.task)
        if "total_steps" in self.overrides:
            raise ValueError("set the steps with --steps (or steps: in the grid file), not total_steps")
        if int(self.steps) <= 0:
            raise ValueError(f"{self.name}: steps must be positive, got {self.steps}")
        cfg = self.config()
        cls = algorithm_class(self.algo)
        parse_options(cls.Options, cfg.extra, cls.name)
        return cfg

    def to_dict(self) -> dict:
        return {
            "task": self.task,
            "method": self.method,
            "algo": self.algo,
            "seed": self.seed,
            "steps": self.steps,
        }


def grid(
    tasks: Iterable[str],
    methods: Iterable[str],
    seeds: Iterable[int],
    steps: int,
    preset: str = "cpu",
    overrides: dict | None = None,
) -> list[Run]:
    """Every task x method x seed."""
    return [
        Run(t, m, int(s), int(steps), preset, dict(overrides or {}))
        for t in tasks
        for m in methods
        for s in seeds
    ]


def _method_of(entry: object, where: str) -> str:
    if isinstance(entry, str):
        return entry
    if isinstance(entry, dict) and "algo" in entry and set(entry) <= {"algo", "options"}:
        return method_spec(str(entry["algo"]), entry.get("options"))
    if isinstance(entry, dict) and len(entry) == 1:  # {lgr2: {k: 5}}
        ((algo, options),) = entry.items()
        return method_spec(str(algo), options)
    raise ValueError(
        f"{where}: an algorithm is ALGO, 'ALGO:opt=v,...', {{algo: A, options: {{...}}}} or {{A: {{...}}}}"
    )


def load_grid(
    path: str | Path, steps: int | None = None, preset: str = "cpu", overrides: dict | None = None
) -> list[Run]:
    """Runs of a YAML grid file: a mapping with a grid (``tasks``, ``algos``, ``seeds``) and/or
    ``runs`` (a list of ``{task, algo, options, seed, steps, preset, set}``), or a bare list of runs.
    ``steps``, ``preset`` and ``set`` at the top are the defaults of every run; a run's own ``set``
    is applied over them, and ``overrides`` (the command line's ``--set``) over everything."""
    data = yaml.safe_load(Path(path).read_text())
    if isinstance(data, list):
        data = {"runs": data}
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping (tasks, algos, seeds, ...) or a list of runs")
    unknown = sorted(set(data) - GRID_KEYS)
    if unknown:
        raise ValueError(f"{path}: unknown keys {unknown}; a grid file has {sorted(GRID_KEYS)}")
    top_steps = data.get("steps", steps)
    top_preset = data.get("preset", preset)
    top_set = _merge(data.get("set") or {})
    cli_set = overrides or {}
    runs: list[Run] = []
    grid_keys = {"tasks", "algos", "seeds"} & set(data)
    if grid_keys:
        missing = sorted({"tasks", "algos", "seeds"} - grid_keys)
        if missing:
            raise ValueError(f"{path}: a grid needs tasks, algos and seeds (missing {missing})")
        if top_steps is None:
            raise ValueError(f"{path}: no steps (give steps: in the file or --steps)")
        methods = [_method_of(a, f"{path}: algos") for a in _as_list(data["algos"])]
        runs += grid(
            _as_list(data["tasks"]),
            methods,
            _as_list(data["seeds"]),
            top_steps,
            top_preset,
            _merge(top_set, cli_set),
        )
    for i, entry in enumerate(data.get("runs") or []):
        where = f"{path}: runs[{i}]"
        if not isinstance(entry, dict) or not {"task", "algo"} <= set(entry):
            raise ValueError(f"{where}: a run is a mapping with at least task and algo")
        bad = sorted(set(entry) - RUN_KEYS)
        if bad:
            raise ValueError(f"{where}: unknown keys {bad}; a run has {sorted(RUN_KEYS)}")
        if ":" in str(entry["algo"]) and entry.get("options"):
            raise ValueError(f"{where}: options both in algo and in options")
        method = _method_of({"algo": entry["algo"], "options": entry.get("options")}, where)
        run_steps = entry.get("steps", top_steps)
        if run_steps is None:
            raise ValueError(f"{where}: no steps (give steps: in the run, at the top or --steps)")
        runs.append(
            Run(
                str(entry["task"]),
                method,
                int(entry.get("seed", 0)),
                int(run_steps),
                str(entry.get("preset", top_preset)),
                _merge(top_set, entry.get("set") or {}, cli_set),
            )
        )
    if not runs:
        raise ValueError(f"{path}: no runs")
    return runs


def _as_list(value: object) -> list:
    return list(value) if isinstance(value, list | tuple) else [value]


def check_runs(runs: list[Run]) -> dict[str, Config]:
    """Each run's config by name; a ValueError for a bad run or two runs sharing a folder."""
    configs: dict[str, Config] = {}
    for run in runs:
        if run.preset not in PRESETS:
            raise ValueError(f"unknown preset {run.preset!r}; choose from {sorted(PRESETS)}")
        if run.name in configs:
            raise ValueError(f"{run.name} is listed twice")
        try:
            configs[run.name] = run.check()
        except ValueError as e:
            raise ValueError(f"{run.name}: {e}") from None
    return configs


# ---- state on disk --------------------------------------------------------------------------------
def policy_steps(folder: Path) -> int | None:
    """The training steps an exported policy records, None without a readable one."""
    try:
        meta = json.loads((folder / "policy" / "metadata.json").read_text())
        return int(meta["training_steps"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def evaluated_steps(folder: Path) -> int:
    """The step of a run's last evaluation in its metrics.csv, 0 before the first or without a
    readable one: the sweep's progress bar counts these, since one run can take hours."""
    try:
        return MetricsLog(folder / METRICS_CSV).last_step() or 0
    except (OSError, ValueError):  # unreadable (MetricsLog names it): no progress to count
        return 0


def _thousands(steps: int) -> str:
    if steps >= 1_000_000:
        return f"{steps / 1e6:.2f}M"
    return f"{steps / 1e3:.0f}k" if steps >= 10_000 else str(steps)


def is_finished(run: Run, folder: Path, cfg: Config | None = None) -> bool:
    """Final step reached, policy exported, metrics written, and trained with this config (a run
    whose settings changed is handed to the Trainer, which refuses it with the keys that differ)."""
    steps = policy_steps(folder)
    if steps is None or steps < run.steps or not (folder / METRICS_CSV).is_file():
        return False
    try:
        saved = yaml.safe_load((folder / "config.yaml").read_text()) or {}
    except OSError:
        return False
    return not changed_keys(saved, cfg or run.config()) - RESUMABLE_CHANGES


def _write_json(path: Path, data: dict) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    with os.fdopen(fd, "w") as f:
        json.dump(data, f, indent=1)
        f.write("\n")
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)


def read_manifest(out: Path) -> dict:
    try:
        data = json.loads((out / MANIFEST).read_text())
    except (OSError, ValueError):
        return {"runs": {}}
    return data if isinstance(data.get("runs"), dict) else {"runs": {}}


# ---- one run, in a Ray worker ---------------------------------------------------------------------
def train_run(run: Run, folder: str, kill_once: bool = False) -> dict:
    """Train (or resume) one run in ``folder``; returns what the manifest records of it.

    ``kill_once`` is fault injection for tests: after the run's first checkpoint the worker SIGKILLs
    its own process, once per run folder (``KILL_MARKER``), as a machine failure would."""
    started = time.time()
    import torch

    from lgr2_ros.rl.training.trainer import Trainer

    torch.set_num_threads(1)
    cfg = run.config()
    out = Path(folder)
    trainer = Trainer(run.task, run.algo, run.seed, cfg, out, progress=False, tensorboard=False)
    resumed_from = int(trainer.counters["steps"])
    if kill_once and not (out / KILL_MARKER).exists():
        checkpoint = trainer.checkpoint

        def checkpoint_then_die() -> None:
            checkpoint()
            (out / KILL_MARKER).write_text(f"{os.getpid()} {trainer.counters['steps']}\n")
            os.kill(os.getpid(), signal.SIGKILL)

        trainer.checkpoint = checkpoint_then_die
    try:
        result = trainer.train()
    finally:
        trainer.close()
    return {
        "steps": int(trainer.counters["steps"]),
        "resumed_from": resumed_from,
        "eval_success": result.get("success_rate"),
        **({"eval_success_truth": result["truth_success_rate"]} if "truth_success_rate" in result else {}),
        "started_at": started,
        "seconds": round(time.time() - started, 3),
        "node": ray.get_runtime_context().get_node_id() if ray.is_initialized() else None,
        "pid": os.getpid(),
    }


_remote_train = ray.remote(train_run)


def _error(exc: BaseException) -> str:
    """One line for a failed run: the run's own exception, or what Ray says happened to its worker."""
    cause = getattr(exc, "cause", None)
    if isinstance(exc, ray.exceptions.RayTaskError) and isinstance(cause, BaseException):
        exc = cause
    text = str(exc).strip()
    if isinstance(exc, ray.exceptions.RayError):
        lines = [ln for ln in text.splitlines() if ln.strip()]
        text = lines[0] if lines else text
    return f"{type(exc).__name__}: {text}"[:2000]


def _check_reachable(address: str, timeout: float = 5.0) -> None:
    """A HOST:PORT nobody listens on fails here at once (``ray.init`` would retry for minutes)."""
    host, sep, port = address.rpartition(":")
    if not sep or "://" in address or not port.isdigit():
        return  # "auto", ray://..., left to Ray
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as e:
        raise ConnectionError(
            f"no Ray cluster at {address}: {e.strerror or e} (started with `ray start --head`?)"
        ) from None


# ---- the sweep ------------------------------------------------------------------------------------
def run_sweep(
    runs: list[Run],
    out: str | Path,
    *,
    address: str | None = None,
    num_cpus: int | None = None,
    cpus_per_run: float = 1,
    max_retries: int = 3,
    progress: bool = True,
    kill_once: Collection[str] = (),
    log=None,
) -> dict:
    """Run every unfinished run as a Ray task; returns the summary (also the last line of the CLI).

    Joins the Ray instance this process is already connected to, else the cluster at ``address``,
    else starts a local one with ``num_cpus`` CPUs (shut down at the end). ``kill_once``: names of runs
    that kill their own worker once after their first checkpoint (see ``train_run``)."""
    log = log or (lambda msg: tqdm.write(msg, file=sys.stderr))
    t0 = time.perf_counter()
    out = Path(out).resolve()
    configs = check_runs(runs)
    out.mkdir(parents=True, exist_ok=True)
    manifest = read_manifest(out)
    entries: dict[str, dict] = manifest["runs"]
    todo, skipped = [], []
    for run in runs:
        folder = out / run.name
        entry = {**run.to_dict(), "dir": run.name, "config": configs[run.name].to_dict()}
        if is_finished(run, folder, configs[run.name]):
            old = entries.get(run.name, {})
            entry |= {"status": "skipped", "seconds": old.get("seconds"), "steps": policy_steps(folder)}
            skipped.append(run)
        else:
            entry |= {"status": "pending", "seconds": None}
            todo.append(run)
        entries[run.name] = entry
    summary = {"runs": len(runs), "finished": 0, "skipped": len(skipped), "failed": 0}
    if skipped:
        log(f"sweep: skipping {len(skipped)} finished run(s) in {out}")
    if not todo:
        log(f"sweep: all {len(runs)} run(s) already finished; Ray not started")
        manifest["updated"] = time.strftime("%Y-%m-%dT%H:%M:%S")
        _write_json(out / MANIFEST, manifest)
        return {**summary, "nodes": None, "seconds": round(time.perf_counter() - t0, 3), "out": str(out)}

    started_ray = not ray.is_initialized()
    t_init = time.time()
    if started_ray:
        quiet = {"log_to_driver": False, "configure_logging": True, "logging_level": logging.WARNING}
        if address:
            if num_cpus is not None:
                raise ValueError("num_cpus applies to a local cluster, not to one joined with address")
            _check_reachable(address)
            try:
                ray.init(address=address, **quiet)
            except Exception as e:  # ConnectionError, or AuthenticationError when the token is missing
                raise ConnectionError(
                    f"cannot join the Ray cluster at {address}: {_error(e)} (a cluster with token "
                    "authentication needs RAY_AUTH_MODE=token and its token here too)"
                ) from e
        else:
            ray.init(address="local", num_cpus=num_cpus, include_dashboard=False, **quiet)
    init_s = time.time() - t_init
    try:
        nodes = [n for n in ray.nodes() if n.get("Alive")]
        total_cpus = float(ray.cluster_resources().get("CPU", 0))
        manifest["ray"] = {
            "address": ray.get_runtime_context().gcs_address,
            "nodes": len(nodes),
            "cpus": total_cpus,
            "cpus_per_run": cpus_per_run,
            "max_retries": max_retries,
        }
        if cpus_per_run > total_cpus:
            raise ValueError(f"cpus_per_run {cpus_per_run} exceeds the cluster's {total_cpus:g} CPUs")
        task = _remote_train.options(num_cpus=cpus_per_run, max_retries=max_retries)
        refs = {task.remote(r, str(out / r.name), r.name in kill_once): r for r in todo}
        log(
            f"sweep: {len(todo)} run(s) on {len(nodes)} node(s), {total_cpus:g} CPU(s), "
            f"{cpus_per_run:g} per run (Ray up in {init_s:.1f} s)"
        )
        pending = list(refs)
        first_start = math.inf
        run_nodes: set[str] = set()
        bar = tqdm(
            total=len(todo),
            unit="run",
            disable=not progress,
            dynamic_ncols=True,
            file=sys.stderr,
            mininterval=bar_interval(),
        )
        total_steps, steps_at, steps_note = sum(r.steps for r in todo), -math.inf, ""
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=len(pending), timeout=1.0)
                for ref in done:
                    run = refs[ref]
                    entry = entries[run.name]
                    try:
                        result = ray.get(ref)
                    except Exception as exc:  # the run's own error, or its worker lost past max_retries
                        entry |= {"status": "failed", "error": _error(exc)}
                        summary["failed"] += 1
                        log(f"sweep: FAILED {run.name}: {entry['error']}")
                    else:
                        first_start = min(first_start, result["started_at"])
                        run_nodes.add(str(result["node"]))
                        if policy_steps(out / run.name) is None:
                            entry |= {
                                "status": "failed",
                                "error": f"trained on node {result['node']} but {out / run.name}/policy is "
                                "not visible here: --out must be a folder every node shares",
                                **result,
                            }
                            summary["failed"] += 1
                            log(f"sweep: FAILED {run.name}: {entry['error']}")
                        else:
                            entry |= {"status": "finished", "error": None, **result}
                            summary["finished"] += 1
                if done:
                    manifest["updated"] = time.strftime("%Y-%m-%dT%H:%M:%S")
                    _write_json(out / MANIFEST, manifest)
                free = float(ray.available_resources().get("CPU", 0.0))
                running = min(len(pending), round((total_cpus - free) / cpus_per_run))
                if done or time.monotonic() - steps_at >= STEPS_EVERY_S:
                    steps_at = time.monotonic()
                    evaluated = sum(min(evaluated_steps(out / r.name), r.steps) for r in todo)
                    steps_note = f", evaluated {_thousands(evaluated)}/{_thousands(total_steps)} steps"
                bar.set_postfix_str(
                    f"done {summary['finished']}, running {running}, failed {summary['failed']}{steps_note}",
                    refresh=not done and sys.stderr.isatty(),
                )
                bar.update(len(done))
        except KeyboardInterrupt:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise
        finally:
            bar.close()
            manifest["updated"] = time.strftime("%Y-%m-%dT%H:%M:%S")
            _write_json(out / MANIFEST, manifest)
    finally:
        t_down = time.perf_counter()
        if started_ray:
            ray.shutdown()
        shutdown_s = time.perf_counter() - t_down
    return {
        **summary,
        "nodes": len(nodes),
        "run_nodes": len(run_nodes),
        "ray_init_s": round(init_s, 3),
        "first_run_started_s": round(first_start - t_init, 3) if math.isfinite(first_start) else None,
        "ray_shutdown_s": round(shutdown_s, 3),
        "seconds": round(time.perf_counter() - t0, 3),
        "out": str(out),
    }
