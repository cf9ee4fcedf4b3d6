"""Helpers shared by the fault and determinism tests (no tests here).

A tiny dating problem (8 epochs of the "linear" model, a2 and T, 8 walkers, 60 steps in
chunks of 20) that fits in ~1 s in-process, and a child-process script that runs the same
fit (or the CLI) and kills or interrupts itself at an exact step of the sampler, inside or
after emcee's ``HDFBackend.save_step``.  Killing from inside the process makes the moment
of the fault exact and the test deterministic; the external-kill variant is a slow test.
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

#: Where a child may die inside save_step (emcee 3.1 order of writes).
KILL_POINTS = ("start", "chain", "accepted", "random", "after")

CHILD = r'''
import os, signal, sys
import emcee.backends.hdf as hdf

mode, kill_at, point, sig = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
signum = {"KILL": signal.SIGKILL, "INT": signal.SIGINT}[sig]
orig = hdf.HDFBackend.save_step
count = [0]


def die(where):
    if point == where:
        os.kill(os.getpid(), signum)  # SIGINT: KeyboardInterrupt at the next bytecode


def save_step(self, state, accepted):
    count[0] += 1
    if count[0] != kill_at:
        return orig(self, state, accepted)
    # emcee 3.1 HDFBackend.save_step, with the fault injected between its writes
    self._check(state, accepted)
    with self.open("a") as f:
        g = f[self.name]
        it = g.attrs["iteration"]
        die("start")
        g["chain"][it, :, :] = state.coords
        g["log_prob"][it, :] = state.log_prob
        die("chain")
        g["accepted"][:] += accepted
        die("accepted")
        for i, v in enumerate(state.random_state):
            g.attrs["random_state_{0}".format(i)] = v
        die("random")
        g.attrs["iteration"] = it + 1
    die("after")


hdf.HDFBackend.save_step = save_step
if mode == "fit":
    from granular_dating.sampling import fit
    fit(sys.argv[5], checkpoint=sys.argv[6], seed=int(sys.argv[7]), progress=False)
else:
    from granular_dating.cli import main
    sys.exit(main(sys.argv[5:]))
'''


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
