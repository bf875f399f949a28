"""The calibration as a bound (`wmrjax calibrate`, step 4): the largest PI(MSE) (Eq. 67) at the
paper's η found among the family's protocols that reproduce the fixed-gain row.

From each refined cell's protocols and from random points of its family, each also under a
one-period control delay, Adam ascends PI(MSE) of the adaptive law at η = etas[0] (network seed
seeds[0]) through both rollouts, under an augmented Lagrangian that holds the three fixed-gain
numbers within the tolerance: c_j = |m_j / m*_j − 1| − tol ≤ 0.  Each start keeps its step of
largest PI that fits.  The result is the largest PI found, a lower bound on the family's
supremum, not the supremum.  Each kept protocol is rerun at every seed (its spread) and with one
value at a time moved by 1e-12 relative: a protocol whose PI then moves by more than 5 points is
chaotic and reported apart.  It is run for each Jacobian source of `bound_sources`: the network's
increment reading, the paper's literal command-to-pose reading, and the nominal model.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import config as C
from .. import rollout
from ..descent import descend
from ..jacobians import label
from . import sweep
from .verdicts import CHAOS_POINTS, CHAOS_STEP

SOURCES = {  # the adaptive law's Jacobian: the settings that choose it
    "increment": ("adaptation.jacobian=nn", "network.inputs=increment"),
    "command": ("adaptation.jacobian=nn", "network.inputs=command"),
    "nominal": ("adaptation.jacobian=nominal",),
}
LABELS = {
    "increment": label("nn", "increment"),
    "command": label("nn", "command"),
    "nominal": label("nominal"),
}  # as every report names them
RHO = (10.0, 1e4)  # the penalty weight: its start and its cap (doubled at each multiplier update)
UPDATES = 5  # multiplier updates over the ascent


def _sources(v):
    ok = all(isinstance(x, str) and x in SOURCES for x in v) and len(set(v)) == len(v)
    return None if ok else f"a list of distinct names among {', '.join(SOURCES)}"


def _delays(v):
    ok = all(x in (0, 1) and not isinstance(x, bool) for x in v) and len(set(v)) == len(v)
    return None if ok and v else "a list of distinct delays among 0, 1"


KEYS = dict(  # [calibrate] keys of the bound
    bound_steps=C.key("int", 60, "Adam steps of the bound's ascent (0: no bound)", C.nonneg),
    bound_starts=C.key(
        "int", 4, "random starts of the bound per refined cell, beside its protocols", C.nonneg
    ),
    bound_sources=C.key(
        "list",
        tuple(SOURCES),
        "Jacobian sources of the bound: the network's increment or "
        "command reading, the nominal model",
        _sources,
    ),  # fmt: skip
    bound_delays=C.key("list", (0, 1), "control delays [periods] of the bound's starts", _delays),
)


def configs(cell_load, cells, sources) -> dict:
    """{(cell index, source): the adaptive Config}, every one loaded (and refused) up front;
    `cell_load(T_s, T, sets)` loads the base with the cell's settings and these."""
    return {
        (c, s): cell_load(*cell[:2], ["adaptation.enabled=true", *SOURCES[s]])
        for c, cell in enumerate(cells)
        for s in sources
    }


def pieces(cs) -> int:
    """The progress bar's pieces of one cell's bound: its steps and its reruns, per source."""
    return 0 if cs.bound_steps == 0 else len(cs.bound_sources) * (cs.bound_steps + 2)


def _extra_axes(cs, adaptive: bool):
    """The delay and the seed of each member, and for the adaptive law its η."""
    eta = (sweep.Axis("adaptation.eta", None, tuple(cs.etas), None, False),) if adaptive else ()
    return (
        sweep.Axis("sim.control_delay", None, tuple(cs.bound_delays), None, False),
        *eta,
        sweep.Axis("network.seed", None, tuple(cs.seeds), None, False),
    )


def _numbers(pb, sw, values):
    """(k, 3) numbers of the members `values` sets, NaN where a run diverged or passed the
    error bound."""
    k = len(values["network.seed"])
    batch, varies = sweep.chunk_problem(pb, sw, values, np.arange(k))
    m = rollout.sweep(*eqx.partition(batch, varies), log=False).metrics
    ok = m.finite & (m.max_error <= sw.error_bound)
    return jnp.where(ok[:, None], jnp.stack([m.mse, m.smc_u, m.smc_w], -1), jnp.nan)


def _pair(fixed, adaptive, sw_fixed, sw_adaptive):
    """values -> (fixed numbers, adaptive numbers, PI(MSE) [%])."""

    def both(values):
        mf = _numbers(fixed, sw_fixed, values)
        ma = _numbers(adaptive, sw_adaptive, values)
        return mf, ma, 100.0 * (1.0 - ma[:, 0] / mf[:, 0])

    return both


def _excess(mf, target, tol):
    return jnp.abs(mf / target - 1.0) - tol  # c_j ≤ 0: within the tolerance


def ascend(cs, both, maps, start: dict, extra: dict, target, bar) -> dict:
    """Adam on −PI/100 + Σ_j ψ(c_j) with ψ the augmented Lagrangian term of c_j ≤ 0,
    (ρ/2) max(0, c + λ/ρ)² − λ²/(2ρ); λ ← max(0, λ + ρ c) and ρ ← 2ρ at `UPDATES` steps.
    Each member keeps its step of largest PI whose fixed-gain numbers fit."""
    k = len(extra["network.seed"])
    dtype = target.dtype

    def loss(theta, lam, rho):
        values = dict(extra, **{n: maps[n][1](th) for n, th in theta.items()})
        mf, _, pi = both(values)
        c = _excess(mf, target, cs.tolerance)
        psi = rho / 2 * jnp.maximum(0.0, c + lam / rho) ** 2 - lam**2 / (2 * rho)
        return jnp.sum(-pi / 100.0 + jnp.sum(psi, -1)), (pi, c, mf)

    step = eqx.filter_jit(jax.value_and_grad(loss, has_aux=True))
    theta = {n: jnp.asarray(maps[n][0](v), dtype) for n, v in start.items()}
    lam, rho = jnp.zeros((k, 3), dtype), jnp.asarray(RHO[0], dtype)
    every = max(1, cs.bound_steps // UPDATES)
    st = dict(lam=lam, rho=rho, best=np.full(k, -np.inf), kept=jax.tree.map(np.asarray, theta))

    def see(i, theta, loss, aux):  # each member's best feasible PI; then the multipliers
        pi, c, _ = aux
        pi, c_np = np.asarray(pi), np.asarray(c)
        better = np.isfinite(pi) & np.all(c_np <= 0, -1) & (pi > st["best"])
        st["best"] = np.where(better, pi, st["best"])
        st["kept"] = {n: np.where(better, np.asarray(theta[n]), st["kept"][n]) for n in theta}
        bar.step(PI=f"{np.max(st['best']):.3g}")
        if i < cs.bound_steps and (i + 1) % every == 0:  # used from step i + 1 on
            st["lam"] = jnp.maximum(0.0, st["lam"] + st["rho"] * jnp.where(jnp.isfinite(c), c, 0.0))
            st["rho"] = jnp.minimum(2 * st["rho"], RHO[1])

    def value_and_grad(theta, i):
        return step(theta, st["lam"], st["rho"])

    descend(value_and_grad, theta, cs.bound_steps, cs.learning_rate, see)
    values = {n: np.asarray(maps[n][1](jnp.asarray(th))) for n, th in st["kept"].items()}
    return dict(values=values, PI=st["best"])


def _perturbed(values: dict, axes, j: int, a) -> dict:
    """The protocols with axis a's value of member j moved by CHAOS_STEP relative (by
    CHAOS_STEP of its range where it is 0)."""
    v = dict(values, **{a.name: np.array(values[a.name], float)})
    x = v[a.name][j]
    v[a.name][j] = x + (abs(x) if x != 0 else a.range[1] - a.range[0]) * CHAOS_STEP
    return v


def reruns(cs, both_fwd, axes, kept: dict, delays) -> dict:
    """Every kept protocol at every seed and, at seeds[0], with each value moved by
    CHAOS_STEP: its PI spread, its fixed numbers and whether it is chaotic."""
    n, S, A = len(delays), len(cs.seeds), len(axes)
    rows = []  # (member, seed, axis or None)
    for j in range(n):
        rows += [(j, s, None) for s in cs.seeds] + [(j, cs.seeds[0], a) for a in range(A)]
    values = {a.name: np.empty(len(rows)) for a in axes}
    for r, (j, _, a) in enumerate(rows):
        moved = kept if a is None else _perturbed(kept, axes, j, axes[a])
        for ax in axes:
            values[ax.name][r] = moved[ax.name][j]
    extra = dict(
        **{"sim.control_delay": np.asarray([delays[j] for j, _, _ in rows], float)},
        **{"adaptation.eta": np.full(len(rows), cs.etas[0])},
        **{"network.seed": np.asarray([s for _, s, _ in rows], float)},
    )
    mf, _, pi = (np.asarray(x) for x in both_fwd(dict(extra, **values)))
    pi = pi.reshape(n, S + A)
    mf = mf.reshape(n, S + A, 3)
    seeds, moved = pi[:, :S], pi[:, S:]
    shift = np.where(np.isfinite(moved), np.abs(moved - seeds[:, :1]), np.inf)
    return dict(PI_seeds=seeds, fixed=mf[:, 0], shift=np.max(shift, 1, initial=0.0))


def bound(cal, c: int, start: dict, maps: dict, sweep_of, bar) -> dict:
    """Step 4 for cell c of a Calibration, from its refined protocols `start`: {source:
    [protocol, ...]}, each kept protocol with its PI at seeds[0], its spread over the seeds, its
    fixed numbers and its chaos shift; `maps` maps each axis to and from Adam's space and
    `sweep_of(cfg, axes)` makes the cell's sweep."""
    cs, axes, cell = cal.section, cal.axes, cal.cells[c]
    fixed_cfg, rng = cell[2], np.random.default_rng([cs.seed, c])
    k0 = len(next(iter(start.values())))
    lo = np.asarray([a.range[0] for a in axes])
    hi = np.asarray([a.range[1] for a in axes])
    draws = lo + (hi - lo) * rng.random((cs.bound_starts, len(axes)))
    starts = {a.name: np.concatenate([start[a.name], draws[:, i]]) for i, a in enumerate(axes)}
    D = len(cs.bound_delays)
    starts = {n: np.repeat(v, D) for n, v in starts.items()}  # each start at each delay
    k = len(next(iter(starts.values())))
    delays = np.tile(np.asarray(cs.bound_delays, float), k0 + cs.bound_starts)
    extra = {
        "sim.control_delay": delays,
        "adaptation.eta": np.full(k, cs.etas[0]),
        "network.seed": np.full(k, float(cs.seeds[0])),
    }
    sw_f = sweep_of(fixed_cfg, (*axes, *_extra_axes(cs, False)))
    pb_f = C.to_problem(fixed_cfg)
    target = jnp.asarray(cs.target, pb_f.q0.dtype)
    out = {}
    for s in cs.bound_sources:
        sw_a = sweep_of(cal.bound[c, s], (*axes, *_extra_axes(cs, True)))
        both = _pair(pb_f, C.to_problem(cal.bound[c, s]), sw_f, sw_a)
        r = ascend(cs, both, maps, starts, extra, target, bar)
        ok = np.isfinite(r["PI"])
        kept = {n: v[ok] for n, v in r["values"].items()}
        protocols = []
        if ok.any():
            rr = reruns(cs, eqx.filter_jit(both), axes, kept, delays[ok])
            for j, i in enumerate(np.flatnonzero(ok)):
                seeds = rr["PI_seeds"][j]
                fin = seeds[np.isfinite(seeds)]
                protocols.append(
                    dict(
                        control_period=cell[0],
                        duration=cell[1],
                        control_delay=int(delays[i]),
                        start="refined" if i // D < k0 else "random",
                        values={n: float(v[j]) for n, v in kept.items()},
                        fixed=rr["fixed"][j].tolist(),
                        PI=float(r["PI"][i]),
                        PI_seeds=seeds.tolist(),
                        PI_min=float(fin.min()) if fin.size else None,
                        PI_max=float(fin.max()) if fin.size else None,
                        diverged=int((~np.isfinite(seeds)).sum()),
                        shift=float(rr["shift"][j]),
                        chaotic=bool(rr["shift"][j] > CHAOS_POINTS),
                    )
                )
        bar.step()
        out[s] = protocols
    return out


def summary(found: dict, cs) -> dict:
    """The bound's settings and, per source, the largest PI found among the protocols that are
    not chaotic and among the chaotic ones, each with its protocol."""
    sources = {}
    for s in cs.bound_sources:
        ps = sorted(found.get(s, []), key=lambda p: -p["PI"])
        calm = [p for p in ps if not p["chaotic"]]
        wild = [p for p in ps if p["chaotic"]]
        sources[s] = dict(
            protocols=len(ps),
            chaotic=len(wild),
            best=calm[0] if calm else None,
            best_chaotic=wild[0] if wild else None,
        )
    return dict(
        eta=float(cs.etas[0]),
        seed=int(cs.seeds[0]),
        tolerance=cs.tolerance,
        steps=cs.bound_steps,
        starts=cs.bound_starts,
        delays=list(cs.bound_delays),
        sources=sources,
    )


def markdown(b: dict, names) -> list:
    """The bound's lines of calibration.md."""
    lines = [
        "",
        f"**The bound.** The largest PI(MSE) found at η = {b['eta']:g} (network seed "
        f"{b['seed']}) among the family's protocols whose fixed-gain numbers fit within "
        f"{b['tolerance']:.0%}: {b['steps']} steps of gradient ascent from the refined protocols "
        f"and {b['starts']} random starts per cell, each at control delay "
        f"{' and '.join(str(d) for d in b['delays'])}. It is the largest found, a lower bound on "
        "what the family allows. A protocol is chaotic where a change of 1e-12 relative in one "
        f"of its values moves its PI by more than {CHAOS_POINTS:g} points; those are reported "
        "apart. The spread is over the prediction's network seeds.",
        "",
        "| Jacobian | the largest PI found | over the seeds | T_s [s] | T [s] | delay | "
        + " | ".join(names) + " | MSE | SMC_u | SMC_ω | the largest PI, chaotic protocols |",
        "|" + "---|" * (len(names) + 10),
    ]  # fmt: skip
    for s, r in b["sources"].items():
        p, w = r["best"], r["best_chaotic"]
        wild = f"{w['PI']:.1f} % (of {r['chaotic']})" if w else "none"
        if p is None:
            lines.append(f"| {LABELS[s]} | no protocol found that fits |" + " |" * (len(names) + 7)
                         + f" {wild} |")  # fmt: skip
            continue
        spread = (f"{p['PI_min']:.1f} … {p['PI_max']:.1f}" if p["PI_min"] is not None else "–") + (
            f", {p['diverged']} diverged" if p["diverged"] else ""
        )
        lines.append(
            f"| {LABELS[s]} | {p['PI']:.1f} % | {spread} | {p['control_period']:g} | "
            f"{p['duration']:g} | {p['control_delay']} | "
            + " | ".join(f"{p['values'][n]:.4g}" for n in names) + " | "
            + " | ".join(f"{x:.4g}" for x in p["fixed"]) + f" | {wild} |"
        )  # fmt: skip
    return lines
