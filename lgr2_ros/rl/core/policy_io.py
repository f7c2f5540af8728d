"""Exported policies: a folder ``policies/<task>/<algo>/`` that deployment loads without the trainer.

The folder holds ``metadata.json`` (task, algorithm, observation/goal layout, normaliser
statistics, action scale, k, format version, training steps, eval success, and the
SHA-256 of every weights file) and the weights (``*.pt``, tensors only, loaded with
``weights_only=True``). Loading checks all of it and raises ``PolicyLoadError`` naming
what is wrong, so a mismatched or truncated policy never drives an arm silently.
Loading a folder of any kind is ``lgr2_ros.rl.algos.registry.load_policy``.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from lgr2_ros.rl.core.networks import TanhGaussianActor
from lgr2_ros.rl.core.obs_encoding import ObsEncoding
from lgr2_ros.rl.core.records import POLICY_METADATA, dumps

FORMAT = "lgr2_policy"
VERSION = 1
METADATA = POLICY_METADATA


class PolicyLoadError(RuntimeError):
    """The policy folder is missing, corrupt, or does not fit the task it is loaded for."""


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _atomic_write(path: Path, write: Callable[[Path], None]) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    os.close(fd)
    try:
        write(Path(tmp))
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; shipped policies must be readable by every user
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_policy_folder(folder: str | Path, metadata: dict, weights: dict[str, dict]) -> Path:
    """Write weights files (name -> state_dict) and the metadata that lists their checksums."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    files = {}
    for name, state in weights.items():
        path = folder / f"{name}.pt"
        _atomic_write(path, lambda p, s=state: torch.save({k: v.detach().cpu() for k, v in s.items()}, p))
        files[name] = {"file": path.name, "sha256": sha256(path)}
    meta = {"format": FORMAT, "version": VERSION, **metadata, "weights": files}
    _atomic_write(folder / METADATA, lambda p: p.write_text(dumps(meta, indent=2) + "\n"))
    return folder


def read_metadata(folder: str | Path) -> dict:
    path = Path(folder) / METADATA
    if not path.is_file():
        folder = Path(folder)
        if not folder.exists():
            raise PolicyLoadError(f"{folder} does not exist (no {METADATA} to read)")
        if (folder / "policy" / METADATA).is_file():
            raise PolicyLoadError(f"{folder} is a training run; its policy is {folder / 'policy'}")
        if not folder.is_dir():
            raise PolicyLoadError(f"{folder} is a file; a policy is a folder with a {METADATA}")
        raise PolicyLoadError(f"{folder}: no {METADATA}; is this an exported policy folder?")
    try:
        meta = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise PolicyLoadError(f"{path}: corrupt metadata ({exc})") from exc
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise PolicyLoadError(f"{path}: not an {FORMAT} metadata file")
    if meta.get("version") != VERSION:
        raise PolicyLoadError(f"{path}: format version {meta.get('version')} but this code reads {VERSION}")
    for key in ("task", "algorithm", "kind", "weights"):
        if key not in meta:
            raise PolicyLoadError(f"{path}: metadata lacks {key!r}")
    return meta


def load_weights(folder: str | Path, meta: dict, name: str) -> dict[str, torch.Tensor]:
    entry = meta["weights"].get(name)
    if entry is None:
        raise PolicyLoadError(f"{folder}: metadata lists no weights named {name!r}")
    path = Path(folder) / entry["file"]
    if not path.is_file():
        raise PolicyLoadError(f"{path}: weights file missing")
    if sha256(path) != entry["sha256"]:
        raise PolicyLoadError(f"{path}: checksum mismatch (corrupt or replaced weights)")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:
        raise PolicyLoadError(f"{path}: cannot read weights ({exc})") from exc


def check_task(meta: dict, env=None, task: str | None = None) -> None:
    """Fail clearly if the policy was trained for another task or another observation layout."""
    if task is not None and meta["task"] != task:
        raise PolicyLoadError(f"policy was trained for task {meta['task']!r}, not {task!r}")
    if env is None:
        return
    spaces = env.observation_space
    got = {
        "obs_dim": spaces["observation"].shape[0],
        "goal_dim": spaces["desired_goal"].shape[0],
        "act_dim": env.action_space.shape[0],
    }
    for key, value in got.items():
        if key in meta and int(meta[key]) != int(value):
            raise PolicyLoadError(
                f"policy {key} is {meta[key]} but the environment's is {value} (task {meta['task']!r})"
            )


class FlatPolicy:
    """A goal-conditioned actor with its normaliser: numpy in, action out; no trainer needed."""

    def __init__(self, meta: dict, actor_state: dict[str, torch.Tensor]) -> None:
        self.meta = meta
        net, norm = meta["network"], meta["normalizer"]
        try:
            self.encoding = ObsEncoding(meta.get("obs_encoding", "raw"), int(meta["obs_dim"]))
        except ValueError as exc:
            raise PolicyLoadError(str(exc)) from exc
        self.actor = TanhGaussianActor(
            self.encoding.dim + meta["goal_dim"],
            meta["act_dim"],
            net["hidden"],
            net["layers"],
            net["activation"],
        )
        try:
            self.actor.load_state_dict(actor_state)
        except RuntimeError as exc:
            raise PolicyLoadError(f"actor weights do not match the metadata's network: {exc}") from exc
        self.actor.eval()
        self.mean = np.concatenate([norm["obs_mean"], norm["goal_mean"]])
        self.std = np.concatenate([norm["obs_std"], norm["goal_std"]])
        self.clip, self.clip_obs = norm["clip"], norm["clip_obs"]
        self.scale = np.asarray(meta["action_scale"])
        self.bias = np.asarray(meta["action_bias"])

    @classmethod
    def from_folder(cls, folder: Path, meta: dict) -> FlatPolicy:
        return cls(meta, load_weights(folder, meta, "actor"))

    def reset(self) -> None:
        """Flat policies keep no state between steps."""

    @torch.inference_mode()
    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        x = np.concatenate([self.encoding(obs["observation"]), obs["desired_goal"]], axis=-1)
        x = np.clip((np.clip(x, -self.clip_obs, self.clip_obs) - self.mean) / self.std, -self.clip, self.clip)
        a = self.actor.deterministic(torch.as_tensor(x, dtype=torch.float32)).double().numpy()
        return a * self.scale + self.bias
