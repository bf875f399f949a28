"""A plant outside JAX in the loop of Fig. 3: the protocol, a wmrjax platform behind it, and
the loop that drives one with the controller (docs/PLANTS.md).

    plant.reset(pose) -> (pose, velocity)        # the robot placed at pose, at rest
    plant.apply(v_c, Ts) -> (pose, velocity)     # v_c held for one period, then measured
    plant.close()                                # optional

A measurement is the pose (x, y, θ) of the tracked point in the world frame and the velocity
(u, ω) in the robot's frame.  Row k of a log is the sample at t_k = k T_s, and command k is
held over [t_k, t_k+1): `drive` sends v_c(k) after measuring sample k.
"""

from __future__ import annotations

import importlib
from typing import Protocol

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import members
from .config import ConfigError, to_problem
from .controller import Controller
from .rollout import Problem


class Plant(Protocol):
    def reset(self, pose) -> tuple: ...

    def apply(self, v_c, Ts: float) -> tuple: ...


@eqx.filter_jit
def _period(pb: Problem, state, s, v_c, k):
    noise = pb.sensor.draw(members.key(pb.seed), k, pb.n, s.dtype)
    t = k * pb.Ts
    return pb.platform.period(state, s, v_c, t, pb.Ts, pb.n, pb.integrator, noise)


class Simulated:
    """A wmrjax platform as an outside plant: `period` of the config's platform, the one
    `rollout.run` steps (its noise and disturbance included), one call a period."""

    name = "simulated"

    def __init__(self, cfg):
        self.pb = to_problem(cfg)

    def reset(self, pose):
        s = jnp.concatenate([jnp.asarray(pose, self.pb.q0.dtype), self.pb.v0])
        self.s, self.k = s, jnp.asarray(0)
        self.state = None
        return s[:3], s[3:]

    def apply(self, v_c, Ts):
        if self.state is None:  # as rollout.init: the memory of a loop holding the first command
            self.state = self.pb.platform.init(
                members.key(self.pb.seed), self.s, self.pb.platform.limit(v_c)
            )
        self.s, self.state, _ = _period(self.pb, self.state, self.s, v_c, self.k)
        self.k = self.k + 1
        return self.s[:3], self.s[3:]


def drive(ctrl: Controller, plant, N: int, progress=None) -> tuple:
    """Run N periods of `ctrl` on `plant` from the config's initial pose: (the controller's
    final state, the log of every sample as numpy arrays, stacked, the last measured state)."""
    pose, vel = plant.reset(np.asarray(ctrl.pb.q0))
    state = ctrl.start(pose, vel)
    rows = []
    for _ in range(N):
        v_c, state = ctrl.step(state, pose, vel)
        if state.log:
            rows.append(state.log)
        pose, vel = plant.apply(np.asarray(v_c), ctrl.Ts)
        if progress is not None:
            progress()
    state = ctrl.finish(state, pose, vel)
    rows.append(state.log)
    log = jax.tree.map(lambda *x: np.stack([np.asarray(a) for a in x]), *rows)
    return state, log, np.concatenate([np.asarray(pose, float), np.asarray(vel, float)])


def run_on(cfg, name: str, progress=None, plant_cfg=None) -> tuple:
    """`drive` the config's controller on the plant `name` (`load`) made from `plant_cfg`
    (default: cfg), closed afterwards."""
    ctrl, plant = Controller(cfg), load(name)(cfg if plant_cfg is None else plant_cfg)
    try:
        return drive(ctrl, plant, cfg.N, progress)
    finally:
        close = getattr(plant, "close", None)
        if close is not None:
            close()


PLANTS = {"simulated": "wmrjax.plant:Simulated", "mujoco": "wmrjax.mujoco_plant:MujocoRobot"}


def load(name: str):
    """A plant class by name (`PLANTS`) or as module:Class; ConfigError if it cannot be had."""
    target = PLANTS.get(name, name)
    if ":" not in target:
        raise ConfigError(f"--plant {name}: expected one of {', '.join(PLANTS)} or module:Class")
    module, cls = target.split(":", 1)
    try:
        return getattr(importlib.import_module(module), cls)
    except ImportError as e:
        extra = " (pip install 'wmrjax[mujoco]')" if name == "mujoco" else ""
        raise ConfigError(f"--plant {name}: cannot import {module}: {e}{extra}") from None
    except AttributeError:
        raise ConfigError(f"--plant {name}: {module} has no {cls}") from None
