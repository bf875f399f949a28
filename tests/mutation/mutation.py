"""Mutation testing of the core modules and the study code that makes numbers (calibrate, the
sweep store): plausible slips applied one at a time, each run against the test suite, to
measure whether the tests would catch a wrong implementation.

    python tests/mutation/mutation.py                  # every mutant
    python tests/mutation/mutation.py --only 3 17      # some of them (numbers as listed)

Each result is kept in mutation.json beside this file (by mutant number, replacing an older result
of the same mutant) and MUTATION.md beside it is written from it once every mutant has one.

Each mutant replaces one exact snippet of one module (a sign, a missing factor, a swapped index,
a dropped wrap or term) in a copy of the repository.  It is run first against the test files
that cover its module (`-x`, stop at the first failure), and if those pass, against the whole
default test command.  `tests/test_golden.py` and `tests/test_mutation_list.py` are left out of
both: the golden record fails for any change of any number, and the list's own test for any
mutant, so either would "kill" every mutant without saying whether a test of the code would
have caught it.  A mutant that no test fails survives.
"""

# ruff: noqa: E501  (the mutant table reads best one mutant a line)
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent

# (module, the exact snippet, its replacement, the slip it stands for)
# fmt: off
MUTANTS = [
    ("robot", "u_dot = p.a * w**2 +", "u_dot = -p.a * w**2 +", "sign of the centripetal term"),
    ("robot", "/ (p.I_c + p.m * p.a**2)", "/ p.I_c", "inertia about A without m a²"),
    ("robot", "(tau_bar[1] - p.m * p.a * w * u)", "(tau_bar[1] + p.m * p.a * w * u)", "sign of the Coriolis term"),
    ("robot", "stack([stack([o, o]), stack([p.L, -p.L])]) / p.R", "stack([stack([o, o]), stack([-p.L, p.L])]) / p.R", "wheels swapped in B̄"),
    ("robot", "stack([o, o / p.L]), stack([o, -o / p.L])", "stack([o, o * p.L]), stack([o, -o * p.L])", "B̄⁻¹ multiplies by L"),
    ("robot", "-s * w, c * w)", "s * w, c * w)", "sign of ċ in dynamics_cs"),
    ("robot", "(u * c, u * s, w, v_d[0]", "(u * s, u * c, w, v_d[0]", "cos and sin swapped in dynamics_cs"),
    ("controllers", "stack([-s, c, z])", "stack([s, c, z])", "sign in T_e"),
    ("controllers", "e.at[2].set(wrap(q_r[2] - q[2]))", "e.at[2].set(q_r[2] - q[2])", "heading error not wrapped"),
    ("laws", "v_r * cos_e + K[0] * e_x", "v_r * cos_e + K[0] * e_y", "e_x and e_y swapped in u_c"),
    ("laws", "w_r + K[1] * v_r * e_y + K[2] * v_r", "w_r + K[1] * e_y + K[2] * v_r", "v_r missing in ω_c"),
    ("laws", "K[2] * v_r * sin_e\n", "K[2] * v_r * e_th\n", "sin e_θ read as e_θ in ω_c"),
    ("rollout", "dvc_dK = pb.law.dvc_dK(e_p, v_r, w_r, carry.gains.K)", "dvc_dK = pb.law.dvc_dK(e_p1, v_r, w_r, carry.gains.K)", "∂v_c/∂K at e_p(k+1)"),
    ("controllers", "loop.kd * (e_c - e_c_prev) / dt", "loop.kd * (e_c_prev - e_c) / dt", "sign of the D term"),
    ("controllers", "return jnp.clip(tau, -robot.tau_max, robot.tau_max)", "return tau", "torque limit dropped"),
    ("controllers", "return jnp.pi - jnp.mod(jnp.pi - angle, 2 * jnp.pi)", "return jnp.mod(angle, 2 * jnp.pi)", "wrap to [0, 2π)"),
    ("integrators", "(a + 2.0 * b + 2.0 * c + d)", "(a + 2.0 * b + c + d)", "RK4 weight of k3"),
    ("integrators", "k4 = f(_axpy(s, dt, k3), t + dt)", "k4 = f(_axpy(s, dt, k2), t + dt)", "RK4 stage 4 from k2"),
    ("references", "stack([jnp.cos(r.heading), jnp.sin(r.heading)])", "stack([jnp.sin(r.heading), jnp.cos(r.heading)])", "linear heading: cos and sin swapped"),
    ("references", "r.amplitude * jnp.sin(2 * jnp.pi * t / r.period)", "r.amplitude * jnp.sin(jnp.pi * t / r.period)", "sinusoid period halved"),
    ("references", "r.radius * stack([jnp.sin(phi), 1 - jnp.cos(phi)])", "r.radius * stack([jnp.cos(phi), 1 - jnp.sin(phi)])", "circle: cos and sin swapped"),
    ("references", "(p_dot[0] * p_ddot[1] - p_dot[1] * p_ddot[0]) / speed2", "(p_dot[1] * p_ddot[0] - p_dot[0] * p_ddot[1]) / speed2", "sign of ω_r"),
    ("references", "jnp.arctan2(p_dot[1], p_dot[0])", "jnp.arctan2(p_dot[0], p_dot[1])", "atan2 arguments swapped"),
    ("references", "return start + _rotate(i * 0.5 * jnp.pi, local)", "return start + _rotate(-i * 0.5 * jnp.pi, local)", "square turns clockwise"),
    ("platform", "return jnp.where(on, dist.d, jnp.zeros_like(dist.d))", "return jnp.where(on, -dist.d, jnp.zeros_like(dist.d))", "sign of the disturbance"),
    ("platform", "on = (t >= dist.start) & (t < dist.end)", "on = (t >= dist.start) & (t < dist.start)", "disturbance window never on"),
    ("platform", "return v_c_prev - s[3:]  #", "return jnp.zeros_like(v_c_prev)  #", "derivative kick at start"),
    ("platform", "v + noise[j.astype(jnp.int32)]", "v + noise[0]", "one noise sample for every substep"),
    ("platform", "key = jax.random.fold_in(jax.random.fold_in(key, 3), k)", "key = jax.random.fold_in(key, 3)", "the same noise every period"),
    ("rollout", "pb.gains.adapt(carry.gains, Js, e_p1, s1[2], dvc_dK)", "pb.gains.adapt(carry.gains, Js, e_p, s1[2], dvc_dK)", "gain gradient at e_p(k) instead of e_p(k+1)"),
    ("adaptation", "return -vecmat(row, dvc_dK)", "return vecmat(row, dvc_dK)", "sign of ∂F/∂K"),
    ("adaptation", "vecmat(gamma * e_p_next, T_e(theta_next))", "vecmat(gamma * e_p_next, jnp.swapaxes(T_e(theta_next), 0, 1))", "T_e transposed in Eq. 37"),
    ("adaptation", "K = optax.projections.projection_box(K + dK, ad.K_min, ad.K_max)", "K = K + dK", "projection dropped"),
    ("adaptation", "optax.trace(decay=ad.beta)", "optax.trace(decay=0.0 * ad.beta)", "momentum dropped"),
    ("platform", "A * (Ts / M_bar_diag(self.robot))[None]", "A * (1 / M_bar_diag(self.robot))[None]", "Eq. 52 without one T_s"),
    ("platform", "[None] * self.loop.kp[None]", "[None] * self.loop.kd[None]", "K_D in place of K_P"),
    ("direct_model", "return matvec(T_e(s[2]), q1 - q) / Ts", "return matvec(T_e(s[2]), q1 - q)", "target not divided by T_s"),
    ("direct_model", "return matmul(transpose(T_e(s[2])), Ts * J)", "return matmul(T_e(s[2]), Ts * J)", "Ĵ rotated the wrong way"),
    ("direct_model", "return members.concatenate([v_c, s[3:]]) if", "return members.concatenate([s[3:], v_c]) if", "features in the wrong order"),
    ("direct_model", "(1 - b1) * g + b1 * m", "(1 - b1) * g + b2 * m", "Adam's first moment decays by β₂"),
    ("dynamic_nn", " - c.kappa * c.F * norm * W\n", "\n", "e-modification dropped from Ŵ"),
    ("dynamic_nn", "c.m0 * vc_dot[0] - c.m0 * c.a0 * w * v_c[1]", "c.m0 * vc_dot[0] + c.m0 * c.a0 * w * v_c[1]", "sign in the nominal model"),
    ("dynamic_nn", "c.G * outer(x, dsig * matvec(W[1:], e_c))", "c.G * outer(x, matvec(W[1:], e_c))", "σ' dropped from V̂"),
    ("dynamic_nn", "tau_bar + vecmat(_biased(sig), W)", "tau_bar - vecmat(_biased(sig), W)", "sign of the network's torque"),
    ("metrics", "return (fixed - adaptive) / fixed * 100.0", "return (fixed - adaptive) / adaptive * 100.0", "PI over the adaptive value"),
    ("metrics", "    P[:, 1:] *= 2.0\n", "", "one-sided PSD not doubled"),
    ("metrics", "smc_w=float(np.sum(np.abs(v_c[:, 1]))),", "smc_w=float(np.sum(np.abs(v_c[:, 0]))),", "SMC_ω from u_c"),
    ("rollout", "ref1 = evaluate(t + pb.Ts, pb.ref)", "ref1 = evaluate(t, pb.ref)", "next sample's reference at t_k"),
    ("rollout", "v_c = v_made + pb.delay * (carry.acc.v_prev - v_made)", "v_c = v_made", "control delay ignored"),
    ("rollout", "mse = acc.e2 / N", "mse = acc.e2 / (N - 1)", "MSE over N − 1"),
    ("rollout", "e_tr = jnp.hypot(e_p[0], e_p[1])", "e_tr = jnp.hypot(e_p[0], e_p[2])", "e_tr from e_θ"),
    ("rollout", "smc_u=acc.smc_u + jnp.abs(v_c[0]),", "smc_u=acc.smc_u + jnp.abs(v_made[0]),", "SMC_u of the command made, not sent"),
    ("dynamic_nn", "+ c.K_Z * (Z + c.Z_M) * e_c", "- c.K_Z * (Z + c.Z_M) * e_c", "sign of the robustifying term"),
    ("platform", "(r.m * (1.0 + error), r.I_c * (1.0 + error))", "(r.m * (1.0 - error), r.I_c * (1.0 - error))", "nominal model heavy, not light"),
    ("platform", "u_dot + d[0], w_dot", "u_dot, w_dot", "velocity-input platform: disturbance dropped from u̇"),
    ("platform", "w_dot = (-th_t[4] * u * w - th_t[5] * w", "w_dot = (th_t[4] * u * w - th_t[5] * w", "velocity-input platform: sign of θ5 u ω"),
    ("platform", "d = scale * disturbance_at(t, self.disturbance)", "d = disturbance_at(t, self.disturbance)", "velocity-input platform: disturbance not divided by M̄"),
    ("platform", "A * (Ts / self.theta[:2])[None]", "A * (Ts * self.theta[:2])[None]", "velocity-input platform: Eq. 52 × θ instead of ÷ θ"),
    ("platform", "model.theta.at[:2].multiply(1.0 + error)", "model.theta.at[:2].multiply(1.0 - error)", "velocity-input nominal model heavy, not light"),
    ("platform", "jnp.clip(v_c[1], -r.w_max, r.w_max)", "jnp.clip(v_c[1], -r.u_max, r.u_max)", "ω command limited by u_max"),
    ("jacobians", "self.model).nominal(self.error)", "self.model).nominal(0.0 * self.error)", "nominal source ignores its model error"),
    ("studies/calibrate", "d = np.sum(r**2, -1)", "d = np.sum(r, -1)", "calibrate: misfit of signed log ratios"),
    ("studies/calibrate", 'better = np.isfinite(d) & (d < kept["d"])', "better = np.isfinite(d)", "calibrate: refinement keeps the last step, not the best"),
    ("studies/sweep/store", 'elif str(res["inputs"]) != inputs:', "elif False:", "sweep store: a chunk of other inputs kept"),
    ("studies/sweep/store", "cols[a.name] = v * (b[a.index] if isinstance(b, tuple) else b)", "cols[a.name] = v", "sweep store: a relative axis' column holds its multiplier"),
    ("jacobians", "(pb.platform if self.model is None else self.model)", "pb.platform", "nominal_of = config ignored: the model follows the simulated robot"),
    ("trig", "near = jnp.abs(x) < LIMIT", "near = jnp.abs(x) < jnp.inf", "beyond the exact reduction a wrong value, not NaN"),
    ("studies/sweep/spec", "sw, [*sets, *v.set], platform", "sw, sets, platform", "sweep variants: a variant's set dropped"),
    ("studies/sweep/variants", "        check_claim(sub, manifest_of(v, M), v)", "        pass", "sweep variants: a variant's folder not checked before the first runs"),
    ("platform", "step = stack([r.du_max, r.dw_max]) * Ts", "step = stack([r.du_max, r.du_max]) * Ts", "ω setpoint ramped at du_max"),
    ("jacobians", "acted = model.ramp(memory[0], obs.v_c, obs.Ts)", "acted = model.limit(obs.v_c)", "nominal source: its model's setpoint not ramped"),
    ("studies/identify_model", "Au = np.stack([du, -(wm**2), um], 1)", "Au = np.stack([du, wm**2, um], 1)", "identify step 1: the sign of θ3's regressor"),
    ("studies/identify_firmware", "explained=float(1 - np.var(e[:, i]) / np.var(v[:, i]))", "explained=float(1 - np.var(e[:, i]) / np.var(sim[:, i]))", "identify: variance explained against the simulated velocity's variance"),
    ("platform", "step = stack([r.du_max, r.dw_max]) * Ts", "step = stack([r.du_max, r.dw_max]) * 0.05", "ramp step at a fixed T_s of 0.05 s"),
    ("platform", "return jnp.clip(v, acted - step, acted + step)", "return jnp.clip(v, acted - 2 * step, acted + step)", "ramp asymmetric: down twice as fast as up"),
    ("studies/verdicts", "return bool(paper / 2 <= x <= 2 * paper)", "return bool(paper / 3 <= x <= 3 * paper)", "verdicts: the 'reproduces' band widened to a factor of three"),
    ("studies/calibrate", "d = jnp.sum(jnp.log(m / target) ** 2, -1)", "d = jnp.sum(jnp.abs(jnp.log(m / target)), -1)", "calibrate: refinement minimises Σ|log| instead of the reported Σ log²"),
    ("laws", "jnp.sinc(e_th / jnp.pi)", "jnp.sinc(e_th)", "Samson's law: sinc of e_θ in units of π"),
    ("laws", "+ K[2] * e_th", "+ K[2] * v_r * e_th", "Samson's law: heading term scaled by v_r"),
    ("descent", "opt.update(finite_gradient(g), state, theta)", "opt.update(g, state, theta)", "descent: a non-finite gradient entry not held"),
    ("studies/identify", 'bad += [(i, "a negative damping") for i in (3, 5) if theta[i] < 0]', "pass", "identify: a negative damping accepted"),
    ("studies/sweep/spec", 'if k in swept or (k.startswith("reference.") and "reference" in swept):', "if False:", "sweep: a set of an axis' key silently overwritten"),
    ("platform", "jnp.where(now, robot.I_c * s, robot.I_c)", "jnp.where(now, robot.I_c, robot.I_c)", "change: a payload leaves the inertia"),
    ("platform", "return jnp.where(on(change, t)[None], -change.drag * v,", "return jnp.where(on(change, t)[None], change.drag * v,", "change: drag pushes instead of drags"),
    ("platform", "th_t = th.at[:2].multiply(k)", "th_t = th.at[:1].multiply(k)", "change: payload on velocity_input scales θ1 only"),
    ("platform", "_unchanged(_undisturbed(platform)),", "_undisturbed(platform),", "change: the PD nominal model sees the change untold"),
    ("studies/verdicts", "if min(pis) > 0 and med >= POINTS:", "if med >= POINTS:", "verdicts: helps without every seed positive"),
    ("studies/verdicts", "np.abs(K - K0) > MOVED * np.abs(K0)", "np.abs(K - K0) > MOVED", "verdicts: moved judged in absolute, not relative, terms"),
    ("studies/transfer", "pi = PI(mse_f, p[\"mse\"])", "pi = PI(p[\"mse\"], mse_f)", "transfer: PI with fixed and adaptive swapped"),
    ("studies/transfer", "2 * tau * r.half_axle / (inertia * r.wheel_radius)", "2 * tau / (inertia * r.wheel_radius)", "transfer: the turn-rate wheel limit without L"),
    ("studies/verdicts", "if decided[b] == FAILS and len(diff) == 1:", "if decided[b] == FAILS:", "claims: depends on X though the families differ in two axes"),
    ("studies/verdicts", "keep = [bool(x) for x, c in zip(ok, chaotic) if not c]", "keep = [bool(x) for x in ok]", "claims: a chaotic run decides its family"),
    ("studies/verdicts", "abs(b - a) > CHAOS_POINTS / 100 * abs(a)", "abs(b - a) > CHAOS_POINTS * abs(a)", "claims: the twin's shift judged 100 × too loosely"),
    ("studies/claims", 'ok = [r["dynamic"] <= r["indirect"] / MUCH for r in runs]', 'ok = [r["dynamic"] <= r["indirect"] for r in runs]', "claims: Fig. 7's \"much better\" tested as better"),
    ("studies/claims", '[np.asarray(run["log"]["t"]) >= T_tr]', '[np.asarray(run["log"]["t"]) >= 0]', "claims: Fig. 19 over the whole run, transient included"),
    ("controllers", "tau = loop.kp * e + loop.kd * (e - e_prev) / dt", "tau = loop.kp * e + loop.kd * (e_prev - e) / dt", "per-wheel loop: the derivative term's sign"),
    ("controllers", "return stack([stack([S, L * D]), stack([L * D, L**2 * S])]) / R2", "return stack([stack([S, z0 := 0 * D]), stack([z0, L**2 * S])]) / R2", "per-wheel loop: the (u, ω) gain without its coupling"),
    ("controllers", "return stack([c[0], c[1], q[2]])", "return stack([q[0], q[1], q[2]])", "tracked point: the axle tracked when C is asked for"),
    ("jacobians", "A = S_A(theta) if robot is None else S_C(theta, robot)", "A = S_A(theta)", "tracked point: the analytic J of A when C is tracked"),
    ("direct_model", "q, q1 = (s[:3], s_next[:3]) if pose is None else (pose(s[:3]), pose(s_next[:3]))", "q, q1 = s[:3], s_next[:3]", "tracked point: the network learns A's motion when C is tracked"),
    ("studies/result", 'if f.metadata.get("file", True) and not (f.metadata.get("optional") and v is None):', 'if f.metadata.get("file", True):', "results: an unset optional field written as null"),
    ("studies/result", "        if need - set(data):", "        if False:", "results: a record without a field read without a word"),
    ("plant", "load(name)(cfg if plant_cfg is None else plant_cfg)", "load(name)(cfg)", "predict: the plant made from the model's config"),
    ("studies/predict", "**{s: getattr(model_cfg, s) for s in PLATFORM_SECTIONS}", "platform=model_cfg.platform", "predict: a given model without its [robot] and [velocity_loop]"),
    ("platform", "return jnp.clip(xi + wheel_rates(e_c, self.robot) * Ts, -reach, reach)", "return xi + wheel_rates(e_c, self.robot) * Ts", "pi: the integral part unbounded"),
    ("platform", "-T * jnp.tanh(w / w_t)", "T * jnp.tanh(w / w_t)", "pi: the scrub pushes the turn on"),
    ("platform", "r.R * (shift[0] - shift[1]) / (2 * r.L)", "r.R * (shift[1] - shift[0]) / (2 * r.L)", "pi: the integral's turn from the wheels swapped"),
    ("mujoco_plant", "robot = dict(mass=m + 2 * I_w / R**2,", "robot = dict(mass=m,", "the robot's pi file without the wheels' spin inertia"),
    ("studies/robustness", 'if kind == "velocity_input":', "if False:", "robustness: a velocity-input platform accepted"),
    ("studies/robustness", "raw=raw if platform is None else dict(raw, platform=C.read_toml(platform)),", "raw=raw,", "robustness: a folder of another platform mixed in"),
    ("studies/identify_pi", 'lambda z: _jacobian(jnp.asarray(z), *data, n), kept["z"])', 'lambda z: _jacobian(jnp.asarray(z), *data, n), kept["z"], 0)', "identify pi: Adam's fit not finished by Levenberg–Marquardt"),
    ("studies/identify_model", "b = rng.integers(0, len(r), len(r))", "b = np.arange(len(r))", "the bootstrap without resampling"),
    ("studies/identify_model", "if np.isfinite(L1) and L1 < L:", "if np.isfinite(L1):", "Levenberg–Marquardt takes a step that raises the loss"),
    ("studies/predict", "platform=dataclasses.replace(p, theta=tuple(d)))", "platform=p)", "predict: the bootstrap's draws all the fit's θ"),
    ("studies/predict", 'far = real < b["lo"] / FACTOR or real > FACTOR * hi', "far = real > FACTOR * hi", "predict: a plant below the band not named"),
    ("studies/identify_firmware", "for X in (own, np.concatenate([own, v], 1)))", "for X in (own, own))", "identify: the feedback test without the velocities"),
    ("studies/identify_firmware", 'own = np.concatenate([np.ones((N - L, 1)), lags(c, OWN_LAGS)], 1)', 'own = np.concatenate([np.ones((N - L, 1)), lags(c, 1)], 1)', "identify: the feedback test without the command's own past"),
]
# fmt: on

# the test files that cover each module (run first, to kill a mutant quickly)
COVERS = {
    "robot": ["test_plant.py", "test_equations.py", "test_closed_loop.py"],
    "controllers": ["test_closed_loop.py", "test_jacobians.py", "test_equations.py"],
    "laws": ["test_laws.py", "test_closed_loop.py", "test_equations.py"],
    "descent": ["test_descent.py", "test_tune.py"],
    "studies/identify": ["test_identify.py", "test_identify_firmware.py", "test_contract.py"],
    "studies/identify_model": ["test_identify.py", "test_identify_firmware.py"],
    "studies/identify_firmware": ["test_identify.py", "test_identify_firmware.py"],
    "studies/identify_pi": ["test_identify_pi.py"],
    "studies/report": ["test_contract.py", "test_docs.py"],
    "studies/verdicts": ["test_verdicts.py", "test_study.py"],
    "studies/claims": ["test_study.py", "test_verdicts.py"],
    "studies/transfer": ["test_transfer.py"],
    "integrators": ["test_plant.py"],
    "references": ["test_references.py", "test_equations.py"],
    "platform": [
        "test_pi_platform.py",
        "test_platforms.py",
        "test_change.py",
        "test_equations.py",
        "test_plant.py",
        "test_closed_loop.py",
        "test_jacobians.py",
    ],
    "adaptation": ["test_adaptation.py", "test_equations.py", "test_jacobians.py"],
    "jacobians": ["test_jacobians.py", "test_platforms.py"],
    "trig": ["test_trig.py"],
    "direct_model": ["test_adaptation.py", "test_jacobians.py"],
    "dynamic_nn": ["test_equations.py", "test_study.py"],
    "metrics": ["test_metrics.py", "test_equations.py"],
    "rollout": ["test_closed_loop.py", "test_equations.py"],
    "studies/calibrate": ["test_calibrate.py"],
    "studies/sweep/store": ["test_sweep_integrity.py", "test_sweep.py"],
    "studies/sweep/spec": ["test_sweep.py", "test_contract.py"],
    "studies/sweep/variants": ["test_sweep.py"],
    "studies/result": ["test_results.py"],
    "plant": ["test_plant_loop.py"],
    "studies/predict": ["test_plant_loop.py"],
    "mujoco_plant": ["test_pi_platform.py", "test_plant_loop.py"],
    "studies/robustness": ["test_tune.py"],
}
# the golden record fails for any change of any number, and the mutation list's own test for
# any mutant (its snippet is gone): neither says whether a test of the code caught the slip
SKIP = ["--ignore=tests/test_golden.py", "--ignore=tests/test_mutation_list.py"]


def _pytest(work: Path, args: list, timeout: float) -> tuple[bool, str]:
    env = dict(os.environ, PYTHONPATH=str(work))
    cmd = [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", "-m", "slow or not slow",
           *SKIP, *args]  # fmt: skip
    try:
        p = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return False, "timeout"
    failed = [ln for ln in p.stdout.splitlines() if ln.startswith(("FAILED", "ERROR"))]
    last = (p.stdout.strip() or p.stderr.strip() or f"exit {p.returncode}").splitlines()[-1]
    return p.returncode == 0, (failed[0].split(" ")[1] if failed else last)


def run(numbers=None, timeout: float = 1800.0):
    """Yield each mutant's result as it is known."""
    work = Path(tempfile.mkdtemp(prefix="wmrjax-mutation-"))
    for d in ("wmrjax", "tests", "configs", "benchmarks", "docs", "figures"):  # all the tests read
        shutil.copytree(ROOT / d, work / d, ignore=shutil.ignore_patterns("__pycache__"))
    for f in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / f, work)
    ok, why = _pytest(work, ["tests/test_registry.py", "tests/test_equations.py"], timeout)
    assert ok, f"the unmutated copy fails its tests: {why}"
    for i, (module, old, new, why) in enumerate(MUTANTS, 1):
        if numbers and i not in numbers:
            continue
        path = work / "wmrjax" / f"{module}.py"
        original = path.read_text()
        assert original.count(old) == 1, f"mutant {i}: snippet not found once in {module}.py"
        path.write_text(original.replace(old, new))
        t0 = time.perf_counter()
        try:
            covers = [f"tests/{f}" for f in COVERS[module] if (work / "tests" / f).exists()]
            passed, by = _pytest(work, covers, timeout)
            if passed:
                passed, by = _pytest(work, [], timeout)
        finally:
            path.write_text(original)
        r = dict(n=i, module=module, slip=why, killed=not passed, by=by if not passed else "")
        r["seconds"] = round(time.perf_counter() - t0)
        print(f"{i:3d} {module:13s} {'killed' if r['killed'] else 'SURVIVED':8s} {why}  {by}",
              flush=True)  # fmt: skip
        yield r
    shutil.rmtree(work, ignore_errors=True)


HISTORY = """How it got there: the issue's first mutation run (27 slips, before this suite's
`tests/test_equations.py`) killed 23 (85 %); its survivors (the linear heading's cos and sin
swapped, the disturbance's sign, the gain gradient at e_p(k), the e-modification dropped) are
mutants 19, 25, 30 and 41 here.  Runs of this script on the way found four more that no test
caught (14, the D term's sign; 24, the square turning clockwise; 13, ∂v_c/∂K taken at
e_p(k+1) once the law's derivative is wired in the rollout, outside the gain update; 81,
identify's negative-damping check dropped).  Each got a test that checks it by hand or against
an independent integrator, in `tests/test_equations.py` (81: `tests/test_contract.py`).
The last column names the first test that failed (a mutant runs its module's own test files
first, then the whole suite)."""


def report(results: list[dict]) -> str:
    killed = sum(r["killed"] for r in results)
    lines = [
        "# Mutation testing of the core modules and the study code",
        "",
        "Made by `python tests/mutation/mutation.py` (see its docstring: each mutant against the",
        "default test command without the golden record, `tests/test_golden.py`, and the list's",
        "own test, `tests/test_mutation_list.py`).",
        "",
        f"**{killed} of {len(results)} mutants killed ({100 * killed / len(results):.0f} %).**",
        "",
        HISTORY,
        "",
        "| # | module | slip | result | first failing test |",
        "|---|---|---|---|---|",
    ]
    for r in results:
        res = "killed" if r["killed"] else "**survived**"
        lines.append(f"| {r['n']} | {r['module']} | {r['slip']} | {res} | {r['by']} |")
    return "\n".join(lines) + "\n"


RESULTS = HERE / "mutation.json"

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", type=int, nargs="*", help="mutant numbers to run")
    a = ap.parse_args()
    kept = {r["n"]: r for r in json.loads(RESULTS.read_text())} if RESULTS.exists() else {}
    for r in run(a.only):
        kept[r["n"]] = r
        RESULTS.write_text(json.dumps([kept[n] for n in sorted(kept)], indent=1) + "\n")
    if len(kept) == len(MUTANTS):
        (HERE / "MUTATION.md").write_text(report([kept[n] for n in sorted(kept)]))
        print(report([kept[n] for n in sorted(kept)]))
