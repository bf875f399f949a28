"""`wmrjax identify` with `[identify] model = "pi"`: the `pi` platform (docs/MODEL.md
§Platforms: Eq. 25, a per-wheel PI loop with a torque limit, the floor's scrub) fitted to a log.

The body's scale is given, not fitted: a log of velocities shows the forces only over m, so
m, R and L come from `[identify] robot`.  Fitted by Adam on the windows' simulated response,
as step 2 fits θ (`identify_model`): I_c, a, the wheels' gain K_P, their torque limit τ_max,
the integral gain k_i and the scrub (T_t, ω_t), each positive one in log space, finished by
Levenberg–Marquardt, with the bootstrap's spread as the velocity-input fit has.  Each window
starts from its measured velocity and from the loop's integral at that sample, which the log
itself gives: ξ summed from the logged wheel-rate errors, as the firmware sums what it
measures.  The commands are the setpoint the firmware made of them (`identify_firmware`).
"""

from __future__ import annotations

from dataclasses import replace

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..config import toml_text
from ..controllers import VelocityLoop
from ..descent import descend
from ..platform import Disturbance, PILoop
from ..robot import Robot
from .identify_model import (
    DRAWS,
    disagree,
    polish,
    scale,
    uncertainty,
    window_samples,
    windows,
)

NAMES = ("inertia", "com_offset", "kp", "torque_limit", "integral", "scrub_torque", "scrub_rate")
UNITS = ("kg m²", "m", "N m s/rad", "N m", "1/s", "N m", "rad/s")
REAL = 1  # the index of the one real parameter (a); the others are fitted in log space


def platform(p, body) -> PILoop:
    """The pi platform of parameters p (`NAMES`) on the body (m, R, L), without limits."""
    z = jnp.zeros((), p.dtype)
    m, R, L = (z + b for b in body)
    robot = Robot(m=m, I_c=p[0], a=p[1], R=R, L=L, tau_max=p[3])
    loop = VelocityLoop(kp=jnp.stack([p[2], p[2]]), kd=jnp.zeros(2, p.dtype), coordinates="wheel")
    return PILoop(robot=robot, loop=loop, integral=p[4], scrub=jnp.stack([p[5], p[6]]),
                  disturbance=Disturbance(start=z, end=z, d=jnp.zeros(2, p.dtype)))  # fmt: skip


def integrals(P: PILoop, v, c, Ts):
    """ξ at each sample before that period's sum: the logged errors summed and bounded as the
    loop sums them (`platform.PILoop.summed`)."""

    def add(xi, vc):
        return P.summed(xi, vc[1] - vc[0], Ts), xi

    return jax.lax.scan(add, jnp.zeros(2, v.dtype), (v, c))[1]


def simulate(P: PILoop, v0, xi0, cmds, Ts, n: int):
    """(u, ω) after each of the window's held commands (W, 2), from v0 and ξ0."""
    s0 = jnp.concatenate([jnp.zeros(3, v0.dtype), v0])
    state = (cmds[0], (cmds[0] - v0, xi0))
    Ts, t0 = jnp.asarray(Ts, v0.dtype), jnp.zeros((), v0.dtype)

    def step(carry, vc):
        s, st = carry
        s1, st1, _ = P.period(st, s, vc, t0, Ts, n)
        return (s1, st1), s1[3:]

    return jax.lax.scan(step, (s0, state), cmds)[1]


def _arrays(log: dict):
    v = jnp.asarray(np.stack([log["u"], log["w"]], 1))
    return v, jnp.asarray(np.stack([log["u_ref"], log["w_ref"]], 1))


def window_residuals(p, body, v, c, Ts, starts, cmds, meas, sc, n: int) -> jax.Array:
    """Each window's simulated minus measured (u, ω), each channel over its scale (B, 2W): the
    windows (`identify_model.windows`) start at the samples `starts` of the log's velocities v
    and commands c."""
    P = platform(p, body)
    xi = integrals(P, v, c, Ts)[starts]
    sim = jax.vmap(lambda a, b, d: simulate(P, a, b, d, Ts, n))(meas[:, 0], xi, cmds)
    return ((sim - meas[:, 1:]) / sc).reshape(len(starts), -1)


def window_loss(p, body, v, c, Ts, starts, cmds, meas, sc, n: int) -> jax.Array:
    """The windows' mean squared error (`window_residuals`)."""
    return jnp.mean(window_residuals(p, body, v, c, Ts, starts, cmds, meas, sc, n) ** 2)


@eqx.filter_jit
def _value_and_grad(z, z0, body, v, c, Ts, starts, cmds, meas, sc, n: int):
    """`window_loss` and its gradient in the search variable z: one program for every log of
    the same shape (both of `identified`'s fits)."""
    return jax.value_and_grad(
        lambda z: window_loss(to_params(z, z0), body, v, c, Ts, starts, cmds, meas, sc, n)
    )(z)


@eqx.filter_jit
def _residuals(z, z0, body, v, c, Ts, starts, cmds, meas, sc, n: int):
    return window_residuals(to_params(z, z0), body, v, c, Ts, starts, cmds, meas, sc, n)


@eqx.filter_jit
def _jacobian(z, z0, body, v, c, Ts, starts, cmds, meas, sc, n: int):
    return jax.jacfwd(_residuals)(z, z0, body, v, c, Ts, starts, cmds, meas, sc, n)


def to_params(z, z0):
    """Parameters from the search variable: z0 + z, exponentiated except a."""
    x = z0 + z
    return jnp.where(jnp.arange(len(NAMES)) == REAL, x, jnp.exp(x))


def start(log: dict, split: int, body, theta) -> np.ndarray:
    """Where the search starts: the velocity-input fit's time constant τ = θ1/θ4 sets K_P =
    m R²/(2τ) and k_i = 1/τ; the largest logged |u̇| sets τ_max = m R max|u̇|; I_c = m L²,
    a = 0, and a scrub of I_c × 1 rad/s² below 0.5 rad/s."""
    m, R, L = body
    tau = float(np.clip(theta[0] / theta[3], 0.02, 10.0)) if theta[3] > 0 else 0.3
    du = float(np.max(np.abs(np.diff(log["u"][:split])))) / log["Ts"]
    I_c = m * L**2
    return np.array([I_c, 0.0, m * R**2 / (2 * tau), m * R * max(du, 0.1), 1 / tau, I_c, 0.5])


def fit(log: dict, split: int, spec, body, theta) -> dict:
    """The pi platform's parameters over the first `split` samples: the best of `[identify]
    steps` Adam steps of 3 × `[identify] learning_rate` in log space (the start included),
    finished by Levenberg–Marquardt (`identify_model.polish`), with the losses at the start,
    after Adam and at the end, the parameters' standard deviations (Gauss–Newton, and a block
    bootstrap over the windows) and `DRAWS` of the bootstrap's parameters
    (`identify_model.uncertainty`)."""
    W, n = window_samples(spec.window, log["Ts"]), spec.substeps
    p0 = start(log, split, body, theta)
    z0 = jnp.asarray(np.where(np.arange(len(NAMES)) == REAL, p0, np.log(np.abs(p0) + 1e-300)))
    v, c = _arrays(log)
    _, cmds, meas = windows(log, 1, split, W)  # from sample 1: ξ has a sample to sum before
    starts = jnp.arange(1, split - W, W)
    data = (z0, jnp.asarray(body, float), v, c, jnp.asarray(log["Ts"]), starts, cmds, meas,
            scale(log, split))  # fmt: skip

    def vg(z):
        return _value_and_grad(z, *data, n)

    first = float(vg(jnp.zeros_like(z0))[0])
    kept = dict(z=jnp.zeros_like(z0), loss=first)

    def see(i, z, value, aux):
        if np.isfinite(float(value)) and float(value) < kept["loss"]:
            kept.update(z=z, loss=float(value))

    def value_and_grad(z, i):
        v, g = vg(z)
        return (v, None), g

    descend(value_and_grad, jnp.zeros_like(z0), spec.steps, 3 * spec.learning_rate, see)
    z, loss, r, J = polish(lambda z: _residuals(jnp.asarray(z), *data, n),
                           lambda z: _jacobian(jnp.asarray(z), *data, n), kept["z"])  # fmt: skip
    u = uncertainty(J, r)
    p = np.asarray(to_params(z, z0))
    linear = np.arange(len(NAMES)) == REAL  # σ of a log-space parameter: p σ_z, to first order
    std = {k: (np.where(linear, u[k], p * u[k])).tolist() for k in ("std", "std_bootstrap")}
    draws = np.asarray(to_params(z[None] + u["steps"][:DRAWS], z0)).tolist()
    body = dict(zip(("mass", "wheel_radius", "half_axle"), map(float, body)))
    return dict(params=dict(zip(NAMES, p.tolist())), loss=loss, loss_start=first,
                loss_descent=kept["loss"], **std, draws=draws, body=body)  # fmt: skip


def free_run(params: dict, body, log: dict, lo: int, n: int) -> dict:
    """The fitted platform run free over the samples [lo, N) from the first one's measured
    velocity and the loop's integral there: per channel as `identify_firmware.free_run`."""
    from .identify_firmware import free_run_errors

    p = jnp.asarray([params[k] for k in NAMES])
    P = platform(p, body)
    v, c = _arrays(log)
    xi = integrals(P, v, c, log["Ts"])
    sim = simulate(P, v[lo], xi[lo], c[lo:-1], log["Ts"], n)
    sim = np.concatenate([np.asarray(v[lo : lo + 1]), np.asarray(sim)])
    return free_run_errors(np.asarray(v[lo:]), sim, log["t"][lo:])


def limits_kept(found: dict, limits: dict) -> dict:
    """The command limits the log shows and the ramps the pi fit kept: those found."""
    both = {k: limits.get(k) for k in ("u_max", "w_max")} | found.get("ramps", {})
    return {k: v for k, v in both.items() if v is not None}


def sections(found: dict, limits: dict) -> dict:
    """The fitted pi platform as a platform file's sections {section: {key: value}}: the body
    given, the parameters fitted, the command limits the log shows and the ramps kept."""
    q, b = found["params"], found["body"]
    return {
        "platform": {"kind": "pi", **limits_kept(found, limits)},
        "robot": dict(b, inertia=q["inertia"], com_offset=q["com_offset"],
                      torque_limit=q["torque_limit"], scrub=(q["scrub_torque"], q["scrub_rate"])),
        "velocity_loop": dict(coordinates="wheel", kp=(q["kp"], q["kp"]), kd=(0.0, 0.0),
                              integral=q["integral"]),
    }  # fmt: skip


def platform_toml(found: dict, limits: dict, source: str, path) -> str:
    """The fitted pi platform as a platform file for `--platform` (`sections`)."""
    return (
        f"# The pi platform identified from {source} by `wmrjax identify` ([identify] model =\n"
        '# "pi"; identify.json holds the fit), its body\'s scale given.  Use it as:\n'
        f"# wmrjax table1 --platform {path}\n" + toml_text(sections(found, limits))
    )


def identified(log: dict, fw, split: int, spec, theta, validate=None) -> dict:
    """The fit on the setpoint the firmware `fw` made of the log's commands: its delay and
    command limits, and its setpoint ramps only where they cut the pi fit's loss too (by the
    share `identify_firmware.SUPPORT`), since the pi loop's torque limit may be what they stood
    for; with its free runs over the held-out samples and over the validation log."""
    from .identify_firmware import SUPPORT, acted

    bare = replace(fw, du_max=None, dw_max=None, wheel_accel=None)
    ramped = replace(fw, wheel_accel=None)
    found = fit(acted(log, bare), split, spec, spec.robot, theta)
    if ramped != bare:
        other = fit(acted(log, ramped), split, spec, spec.robot, theta)
        if other["loss"] < SUPPORT * found["loss"]:
            found, bare = other, ramped
    found["ramps"] = dict(du_max=bare.du_max, dw_max=bare.dw_max)
    a = acted(log, bare)
    found["held_out"] = _channels(free_run(found["params"], spec.robot, a, split, spec.substeps))
    if validate is not None:
        v = free_run(found["params"], spec.robot, acted(validate, bare), 0, spec.substeps)
        found["validation"] = _channels(v)
    return found


def _channels(h: dict) -> dict:
    return {ch: h[ch] for ch in ("u", "w")}


def report_lines(found: dict | None) -> list[str]:
    """The pi fit's lines of identify's report (none without one)."""
    if found is None:
        return []
    b = found["body"]
    lines = [f"  the pi platform (its body given: m {b['mass']:g} kg, R {b['wheel_radius']:g} m, "
             f"L {b['half_axle']:g} m), windows' loss {found['loss_start']:.4g} at its start, "
             f"{found['loss_descent']:.4g} after Adam, {found['loss']:.4g} after "
             "Levenberg–Marquardt; ± 1 σ (Gauss–Newton, a lower bound; block bootstrap over "
             "the windows):"]  # fmt: skip
    sd = zip(found["std"], found["std_bootstrap"])
    lines += [f"    {k:<13} {found['params'][k]:>10.4g} ± {gn:.2g}; ± {bs:.2g} {u}"
              for k, u, (gn, bs) in zip(NAMES, UNITS, sd)]  # fmt: skip
    lines += disagree(found["std"], found["std_bootstrap"], NAMES)
    ramps = {k: v for k, v in found["ramps"].items() if v is not None}
    if ramps:
        lines.append("    the setpoint ramps kept (they cut its loss too): "
                     + ", ".join(f"{k} = {v:.3g}" for k, v in ramps.items()))  # fmt: skip
    for tag in ("held_out", "validation"):
        if tag in found:
            h = found[tag]
            lines.append(f"    {tag.replace('_', ' ')}, pi: u {h['u']['of_rms']:.1%} of its RMS, "
                         f"ω {h['w']['of_rms']:.1%}")  # fmt: skip
    return lines


def on_config(cfg, found: dict, limits: dict):
    """The config cfg on the fitted pi platform: `sections` in place of its own keys."""
    return replace(cfg, **{sec: replace(getattr(cfg, sec), **keys)
                           for sec, keys in sections(found, limits).items()})  # fmt: skip
