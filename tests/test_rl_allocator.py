"""The glibc allocator tuning: SAC updates stop page-faulting their activations in again."""

from __future__ import annotations

import os
import platform
import subprocess
import sys

import pytest

from lgr2_ros.rl.core import allocator

# One cpu-preset SAC update per iteration (3x256 nets, batch 256 + 64 demonstration rows),
# tuned the way the trainer tunes (after torch is imported); prints page faults per update.
PROBE = """
import resource, numpy as np, torch
from lgr2_ros.rl.core.allocator import tune_allocator
from lgr2_ros.rl.core.config import make_config
from lgr2_ros.rl.core.replay import Batch
from lgr2_ros.rl.core.sac import SACAgent
torch.set_num_threads(1); torch.manual_seed(0)
print(tune_allocator())
agent = SACAgent(25, 3, 4, make_config("cpu", {"bf16": False}))
rng = np.random.default_rng(0)
def batch(n):
    f = lambda *s: rng.standard_normal(s).astype(np.float32)
    z = np.zeros(n, int)
    return Batch(f(n, 25), f(n, 3), f(n, 4).clip(-1, 1), -np.ones(n, np.float32), f(n, 25), z, z, z)
b, d = batch(256), batch(64)
for _ in range(3):
    agent.update(b, d)
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(20):
    agent.update(b, d)
print((resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / 20)
"""


def faults_per_update(tune: bool) -> tuple[bool, float]:
    env = {**os.environ, allocator.ENV_SWITCH: "1" if tune else "0"}
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, check=True)
    tuned, faults = out.stdout.split()
    return tuned == "True", float(faults)


def test_the_switch_leaves_the_allocator_alone(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(allocator.ENV_SWITCH, "0")
    assert allocator.tune_allocator() is False


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="mallopt is glibc's")
def test_tuned_updates_reuse_their_activation_memory() -> None:
    tuned, faults = faults_per_update(tune=True)
    assert tuned
    # measured here: 520-750 untuned (activations freshly mapped each update), 12-52 tuned
    assert faults < 200, f"{faults:.0f} page faults per update with the allocator tuned"
