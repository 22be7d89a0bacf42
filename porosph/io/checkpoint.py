"""Checkpoints of time marching (and of the stability test's marches): the fluid state, time,
step and history, with the physics part of the config that wrote them (a checkpoint of
another case is refused)."""
from __future__ import annotations

import json

import numpy as np

from porosph.schema import ConfigError
from porosph.io import atomic_save_npz

# Run-control keys that may differ between an interrupted run and its resumption.
RESUME_FREE = ("max_steps", "max_time", "checkpoint_seconds", "progress_seconds",
               "threads", "tolerance", "stop", "end_time", "snapshots", "stability_periods",
               "unsteady_periods")


def physics_key(config) -> str:
    cfg = json.loads(json.dumps(config))
    for k in RESUME_FREE:
        cfg["run"].pop(k, None)
    cfg.pop("output", None)
    return json.dumps(cfg, sort_keys=True)


def save_checkpoint(path, S, t, step, history, config):
    atomic_save_npz(path, x=S.x, v=S.v, rho=S.rho, a=S.a, drho=S.drho, at=S.at,
                    t=np.array(t), step=np.array(step),
                    history=np.array(json.dumps(history)),
                    config=np.array(physics_key(config)))


def load_checkpoint(path, S, config):
    """Fill the state S from the checkpoint; returns (t, step, history)."""
    with np.load(path, allow_pickle=False) as z:
        _fill_state(z, path, S, config)
        return float(z["t"]), int(z["step"]), json.loads(str(z["history"]))


def _fill_state(z, path, S, config):
    """The fluid state from an open checkpoint, refused for another case's."""
    if str(z["config"]) != physics_key(config):
        raise ConfigError(f"{path}: checkpoint was written for a different config; "
                          "remove it or run without --resume")
    for name in ("x", "v", "rho", "a", "drho"):
        getattr(S, name)[:] = z[name]
    if S.at.shape[0]:                   # the background pressure's push (transport velocity)
        S.at[:] = z["at"]


def save_stability_checkpoint(path, S, loop, probe, phase, t_test, v_steady, rho_steady,
                              config):
    """The stability test's march (porosph.solvers.stability): its state, time, step, chunk
    count and history, the probe's records, the phase ("test", or "unsteady" past an
    unstable state from ``t_test`` on) and the steady state it tests."""
    probe_records = {"t": probe.t, "rate": probe.rate, "deviation": probe.deviation,
                     "verdict": probe.verdict}
    atomic_save_npz(path, x=S.x, v=S.v, rho=S.rho, a=S.a, drho=S.drho, at=S.at,
                    t=np.array(loop.t), step=np.array(loop.step),
                    chunk_index=np.array(loop.chunk_index),
                    history=np.array(json.dumps(loop.history)),
                    probe=np.array(json.dumps(probe_records)), phase=np.array(phase),
                    t_test=np.array(t_test), v_steady=v_steady, rho_steady=rho_steady,
                    config=np.array(physics_key(config)))


def load_stability_checkpoint(path, S, config) -> dict:
    """Fill the state S from a stability checkpoint; returns the rest of what it holds."""
    with np.load(path, allow_pickle=False) as z:
        _fill_state(z, path, S, config)
        return {"t": float(z["t"]), "step": int(z["step"]),
                "chunk_index": int(z["chunk_index"]),
                "history": json.loads(str(z["history"])), "probe": json.loads(str(z["probe"])),
                "phase": str(z["phase"]), "t_test": float(z["t_test"]),
                "v_steady": z["v_steady"].copy(), "rho_steady": z["rho_steady"].copy()}
