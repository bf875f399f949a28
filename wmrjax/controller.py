"""The controller of Fig. 3 alone, for a plant outside JAX: a robot, a simulator, a log.

    ctrl = wmrjax.controller(cfg)                   # the law, gains, Jacobian source, T_s
    state = ctrl.start(pose, velocity)              # at t = 0
    v_c, state = ctrl.step(state, pose, velocity)   # each period, compiled once

`step` at sample k first learns from the period just ended (`rollout.learn`: each source's J
from the observed s_{k−1} → s_k, the gains' update, Eq. 34–40), then makes the command of
period k (`rollout.command`, Eq. 26–27): the two halves `rollout.run` runs around its own
platform.  The exact source needs the true plant's model, so it is refused; the nominal and
analytic ones read the config's platform as the model, and the network warms up on it
(`[network] warmup`, 0: no warm-up).  `finish` learns from the last period; `metrics` gives the
run's metrics (Eq. 63–66) so far.  A loop of `step` on the simulated platform is `run`: to the
bit where XLA emits no FMA, else within the ulps of multiply-adds it fuses in one program only.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import Array

from .config import ConfigError, to_problem
from .jacobians import Observation
from .rollout import Command, Problem, command, init, learn, metrics, sources


class State(NamedTuple):
    carry: Any  # rollout.Carry: the gains, the sources' states, the reference, the sums
    k: Array  # the next sample's index
    pending: Command | None  # the command of the period now running (None before the first)
    log: dict  # the log entry of the last period learnt from (empty before)


def _s(pose, velocity, dtype) -> Array:
    return jnp.concatenate([jnp.asarray(pose, dtype), jnp.asarray(velocity, dtype)])


def _first(pb: Problem, carry, s, k):
    c = command(pb, carry._replace(s=s), k)
    return c.v_c, carry._replace(s=s), c


def _learn(pb: Problem, carry, pending: Command, s, k):
    obs = Observation(pending.s, pending.s, pending.v_c, s, pb.Ts, pending.t)
    tau = jnp.zeros((pb.n, 2), s.dtype)  # an outside plant's torques are not seen
    return learn(pb, carry, pending, obs, None, carry.platform, tau, k - 1)


def _next(pb: Problem, carry, pending: Command, s, k):
    carry, log = _learn(pb, carry, pending, s, k)
    c = command(pb, carry, k)
    return c.v_c, carry, c, log


_COMPILED: dict = {}  # the three programs of a Problem's structure and static values


def _programs(pb: Problem) -> tuple:
    """(pb's arrays, the compiled first, next and learn of its structure): each call flattens
    only a list of arrays and the state, so a step's cost on the host is one dispatch; Problems
    that differ in their arrays alone (η, gains, the robot) share the programs."""
    leaves, treedef = jax.tree_util.tree_flatten(pb)
    where = tuple(eqx.is_array(x) for x in leaves)
    others = tuple(x for x, w in zip(leaves, where) if not w)
    key = (treedef, where, others)
    if key not in _COMPILED:

        def rebuild(arrays):
            it, ot = iter(arrays), iter(others)
            return jax.tree_util.tree_unflatten(
                treedef, [next(it) if w else next(ot) for w in where]
            )

        _COMPILED[key] = tuple(
            jax.jit(lambda arrays, *a, f=f: f(rebuild(arrays), *a)) for f in (_first, _next, _learn)
        )
    return [x for x, w in zip(leaves, where) if w], _COMPILED[key]


class Controller:
    """The adaptive (or fixed-gain) backstepping controller of a config, one period a call."""

    def __init__(self, cfg):
        self.pb = to_problem(cfg)
        forward = [s.name for s in sources(self.pb) if s.forward]
        if forward:
            raise ConfigError(
                f"{cfg.source}: [adaptation] jacobian: {forward[0]!r} differentiates the true "
                "plant, which a controller of an outside plant does not have (expected nominal, "
                "analytic or nn)"
            )
        self.Ts = float(self.pb.Ts)
        self.arrays, programs = _programs(self.pb)
        self._first, self._next, self._learn = (
            (lambda *a, f=f: f(self.arrays, *a)) for f in programs
        )

    def start(self, pose, velocity) -> State:
        """The controller at t = 0, the robot at (pose, velocity) (the network warms up here)."""
        dtype = self.pb.q0.dtype
        s = _s(pose, velocity, dtype)
        pb = eqx.tree_at(lambda p: (p.q0, p.v0), self.pb, (s[:3], s[3:]))
        return State(init(pb), jnp.asarray(0), None, {})

    def step(self, state: State, pose, velocity) -> tuple[Array, State]:
        """(v_c of this period, the next state) from the measured pose and velocity."""
        s = _s(pose, velocity, self.pb.q0.dtype)
        if state.pending is None:
            v_c, carry, c = self._first(state.carry, s, state.k)
            log = {}
        else:
            v_c, carry, c, log = self._next(state.carry, state.pending, s, state.k)
        return v_c, State(carry, state.k + 1, c, log)

    def finish(self, state: State, pose, velocity) -> State:
        """What the controller learns from the last period, without a new command."""
        s = _s(pose, velocity, self.pb.q0.dtype)
        carry, log = self._learn(state.carry, state.pending, s, state.k)
        return State(carry, state.k, None, log)

    def metrics(self, state: State):
        """The metrics (`rollout.Metrics`) of the periods learnt from so far."""
        return metrics(state.carry.acc, int(state.k), min(self.pb.N_tr, int(state.k)))

    def gains(self, state: State) -> Array:
        return state.carry.gains.K


def controller(cfg) -> Controller:
    """The controller of a config (`Controller`)."""
    return Controller(cfg)
