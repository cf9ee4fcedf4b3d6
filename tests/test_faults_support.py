"""Helpers shared by the fault and determinism tests (no tests here).

A tiny dating problem (8 epochs of the "linear" model, a2 and T, 8 walkers, 60 steps in
chunks of 20) that fits in ~1 s in-process, and a child-process script that runs the same
fit (or the CLI) with a clock driven by the steps (a block of the checkpoint every
``FLUSH_STEPS`` steps) and kills or interrupts itself at an exact step, or at an exact stage
of a block's write.  Killing from inside the process makes the moment of the fault exact and
the test deterministic; the external-kill variant is a slow test.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

#: Sampler settings of the tiny fit (scene [sampler] table; checks are not meant to pass).
TINY = {"nwalkers": 8, "max_steps": 60, "check_every": 20, "n_prior_draws": 64,
        "n_starts": 1, "evidence_draws": 10, "max_draws": 1000, "progress": False}

SEED = 3

#: Steps per block in the child: its clock advances one second per step and blocks are
#: written every FLUSH_STEPS seconds, so the blocks end at steps 10, 20, 30, ...
FLUSH_STEPS = 10

#: Where a child may die: after a step is buffered ("step"), or inside the write of the block
#: holding that step, after its stage of the write (granular_dating.inference.checkpoint._stage):
#: the walkers written and fsync-ed ("chain"), the commit record ("commit"), emcee's attributes
#: ("attrs").
KILL_POINTS = ("step", "chain", "commit", "attrs")

CHILD = r"""
import os, signal, sys
from granular_dating.inference import checkpoint as C

mode, kill_at, point, sig = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
signum = {"KILL": signal.SIGKILL, "INT": signal.SIGINT, "TERM": signal.SIGTERM}[sig]
steps = [0]
C.FLUSH_INTERVAL_S = FLUSH_STEPS
C._clock = lambda: float(steps[0])
orig = C.BlockBackend.save_step


def save_step(self, state, accepted):
    steps[0] += 1
    orig(self, state, accepted)
    if point == "step" and steps[0] == kill_at:
        os.kill(os.getpid(), signum)  # SIGINT/SIGTERM: an exception at the next bytecode


def stage(name):
    if point == name and steps[0] >= kill_at:
        os.kill(os.getpid(), signum)


C.BlockBackend.save_step = save_step
C._stage = stage
if mode == "fit":
    from granular_dating.fitting import fit
    fit(sys.argv[5], checkpoint=sys.argv[6], seed=int(sys.argv[7]), progress=False)
else:
    from granular_dating.cli import main
    sys.exit(main(sys.argv[5:]))
""".replace("FLUSH_STEPS", str(FLUSH_STEPS))


def make_scene(directory: Path, *, seed: int = SEED, settings: dict | None = None) -> Path:
    """Write obs.csv and scene.toml (the tiny problem) into ``directory``; return the scene."""
    from granular_dating import evolve

    directory.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    t = np.linspace(10.0, 40.0, 8)
    ev = evolve(t, 0.1, "linear")
    a2 = ev.a2 + 0.002 * rng.standard_normal(t.size)
    T = ev.u * (1 + 0.01 * rng.standard_normal(t.size))
    lines = ["time,a2,a2_err,temperature,temperature_err"]
    for i in range(t.size):
        lines.append(f"{float(t[i])!r},{float(a2[i])!r},0.002,{float(T[i])!r},"
                     f"{float(0.01 * ev.u[i])!r}")
    (directory / "obs.csv").write_text("\n".join(lines) + "\n")
    s = dict(TINY if settings is None else settings)
    sampler = "\n".join(f"{k} = {json.dumps(v)}" for k, v in s.items())
    scene = directory / "scene.toml"
    scene.write_text(f'''name = "tiny"
[observations]
file = "obs.csv"
time_unit = "yr"
temperature_unit = "m2 / s2"
[priors]
impact_time = {{ dist = "uniform", low = "-20 yr", high = "10 yr" }}
delta = {{ dist = "loguniform", low = 1e-3, high = 0.3 }}
tau_c0 = {{ dist = "loguniform", low = "0.1 yr", high = "10 yr" }}
[model]
name = "linear"
[sampler]
seed = {seed}
{sampler}
''')
    return scene


def run_child(args: list[str], *, timeout: float = 300) -> subprocess.CompletedProcess:
    """Run :data:`CHILD` with ``args`` in a fresh interpreter (no inherited hash seed)."""
    env = dict(os.environ)
    env.pop("PYTHONHASHSEED", None)
    env["PYTHONHASHSEED"] = "random"
    return subprocess.run([sys.executable, "-c", CHILD, *args], capture_output=True, text=True,
                          timeout=timeout, env=env)


def chain_record(checkpoint: Path, mode: int = 0) -> dict[str, np.ndarray]:
    """The stored chain of one mode of a checkpoint (read-only)."""
    import emcee

    b = emcee.backends.HDFBackend(str(checkpoint), name=f"mode_{mode}", read_only=True)
    return {"iteration": np.asarray(b.iteration), "chain": b.get_chain(),
            "log_prob": b.get_log_prob(), "accepted": np.asarray(b.accepted)}


def summary_bytes(result, directory: Path) -> bytes:
    """summary.json as written by ``Result.save`` (no figures)."""
    result.save(directory, force=True, figures=False)
    return (directory / "summary.json").read_bytes()
