"""The words a study puts on a set of per-seed PIs (Eq. 67): one rule each, in one place.

- `inactive at this η`: every seed's gains end within `MOVED` (1 %) of where they started;
- `worsens (a seed diverged)`: a seed went non-finite where the fixed gains did not;
- `adaptation helps`: every seed's PI > 0 and the median ≥ `POINTS` (1 point);
- `worsens`: every seed's PI < 0 and the median ≤ −`POINTS`;
- `no clear change`: anything else (the median within a point, or the seeds disagree).
- `chaotic`: most seeds' PI moves by more than 5 points under a 1e-12 nudge (`chaos`); fewer
  chaotic seeds are left out of the word.

`equivalent`: the final gains held fixed from t = 0 do as well (adaptation found a fixed gain).
`reproduces` (within a factor of two) and `reaches` (a search's largest value) compare with the
paper; `readings_agree` two network readings.  A claim is judged per condition family
(`family`, `family_of_pis`: holds, does not hold, mixed), then by `claim` over its families.
"""

from __future__ import annotations

import numpy as np

POINTS = 1.0  # [PI points]: the smallest median effect a verdict calls a change
CHAOS_STEP = 1e-12  # relative nudge of the initial pose (or of one protocol value)
CHAOS_POINTS = 5.0  # PI points a nudge may move a run that is not chaotic
MOVED = 0.01  # relative change of a gain below which adaptation did not act
EQUIVALENT = 0.01  # relative MSE margin within which fixed final gains "do as well"
HELPS, WORSENS, NO_CHANGE = "adaptation helps", "worsens", "no clear change"
INACTIVE, DIVERGED = "inactive at this η", "worsens (a seed diverged)"
CHAOTIC = "chaotic (a 1e-12 nudge moves most seeds' PI by more than 5 points)"


def moved(K0, K_final) -> bool:
    """Whether any gain ended more than `MOVED` (relative) from where it started."""
    K0, K = np.asarray(K0, float), np.asarray(K_final, float)
    return bool(np.any(np.abs(K - K0) > MOVED * np.abs(K0)))


def chaos(fixed_mse: float, p: dict) -> dict:
    """A seed's chaos test: `chaos`, how many PI points its nudged twin (`p["mse_nudged"]`,
    `run.nudged`) moves PI (against `fixed_mse`), and `chaotic`, more than `CHAOS_POINTS`
    (a finite run whose twin diverges is chaotic); None and False where it was not run."""
    a, b = p.get("mse"), p.get("mse_nudged")
    if b is None or not p.get("finite", True) or not fixed_mse:
        return dict(chaos=None, chaotic=False)
    if not np.isfinite(b):
        return dict(chaos=None, chaotic=True)
    shift = abs(100.0 * (b - a) / fixed_mse)  # |PI(f, b) − PI(f, a)|, PI of Eq. 67
    return dict(chaos=float(shift), chaotic=bool(shift > CHAOS_POINTS))


def verdict(pis: list, active: list | None = None, chaotic: list | None = None) -> str:
    """The word for per-seed PIs (None: that seed diverged); `active`: per seed, whether its
    gains moved (`moved`), None where not known; `chaotic`: per seed, whether it is (`chaos`):
    those are left out, and where they are more than half the seeds, the word is `CHAOTIC`."""
    if chaotic is not None and any(chaotic):
        keep = [i for i, c in enumerate(chaotic) if not c]
        if 2 * len(keep) < len(chaotic):
            return CHAOTIC
        pis = [pis[i] for i in keep]
        active = None if active is None else [active[i] for i in keep]
    if active is not None and not any(active):
        return INACTIVE
    if any(x is None or not np.isfinite(x) for x in pis):
        return DIVERGED
    med = float(np.median(pis))
    if min(pis) > 0 and med >= POINTS:
        return HELPS
    if max(pis) < 0 and med <= -POINTS:
        return WORSENS
    return NO_CHANGE


def equivalent(adaptive_mse: list, fixed_final_mse: list) -> bool:
    """Whether the final gains held fixed do as well as adaptation: the median of their MSEs
    at most the worst adaptive seed's × (1 + `EQUIVALENT`)."""
    return bool(np.median(fixed_final_mse) <= max(adaptive_mse) * (1 + EQUIVALENT))


def effect(pis: list, chaotic: list | None = None) -> str:
    """'median % (min … max; d of n diverged; c chaotic, left out)' over the seeds, or one
    run's 'x %'."""
    c = sum(chaotic) if chaotic else 0
    note = f"; {c} of {len(pis)} chaotic, left out" if c else ""
    if c:
        pis = [x for x, ch in zip(pis, chaotic) if not ch]
    ok = [x for x in pis if x is not None and np.isfinite(x)]
    if not ok:
        return "diverged" + note if pis else "chaotic (every seed)"
    d = len(pis) - len(ok)
    tail = (f"; {d} of {len(pis)} diverged" if d else "") + note
    if len(pis) == 1:
        return f"{ok[0]:.1f} %{tail}"
    return f"{np.median(ok):.1f} % ({min(ok):.1f} … {max(ok):.1f}{tail})"


def rank(pis: list) -> float:
    """The median PI where every seed stayed finite, else −inf (to pick the best η)."""
    ok = [x for x in pis if x is not None and np.isfinite(x)]
    return float(np.median(ok)) if ok and len(ok) == len(pis) else -np.inf


def readings_agree(
    per_reading: list, what: str = "the network's reading", both: str = "both readings"
) -> str:
    """Whether PIs under two network readings agree, by the sign and size of their effects:
    each reading's `verdict` (helps, worsens, no clear change) is the same; else the result
    depends on the reading.  `per_reading`: one list of per-seed PIs (None where a seed
    diverged) per reading; `what` and `both` name them otherwise (a sweep's variants)."""
    if any(x is None or not np.isfinite(x) for v in per_reading for x in v):
        return f"depends on {what} (a seed diverged)"
    words = [verdict(list(v)) for v in per_reading]
    if len(set(words)) == 1:
        return f"{both} agree ({words[0]})"
    return f"depends on {what} ({' / '.join(words)})"


REPRODUCES = "reproduces (within a factor of two)"
NOT_REPRODUCED = "does not reproduce (not within a factor of two)"
REACHES = "reaches the paper's value within a factor of two"
SHORT = "short of the paper's value by more than a factor of two"


def reproduces(x: float, paper: float) -> bool:
    """Whether x reproduces the paper's value: within a factor of two, paper/2 ≤ x ≤ 2 paper
    (`REPRODUCES`, else `NOT_REPRODUCED`)."""
    return bool(paper / 2 <= x <= 2 * paper)


def reaches(largest: float, paper: float) -> bool:
    """Whether the largest value a search found (a lower bound on what it allows) reaches the
    paper's within a factor of two, largest ≥ paper/2 (`REACHES`, else `SHORT`)."""
    return bool(largest >= paper / 2)


def shifted(a: float, b: float) -> bool:
    """Whether a compared value a (an RMS, an MSE, a flatness) is chaotic: its nudged twin b
    moves it by more than `CHAOS_POINTS` % of itself (a finite a whose twin is not finite is)."""
    if b is None or not np.isfinite(a):
        return False
    return bool(not np.isfinite(b) or abs(b - a) > CHAOS_POINTS / 100 * abs(a))


HOLDS, FAILS, MIXED = "holds", "does not hold", "mixed"


def family(ok: list, chaotic: list | None = None) -> dict:
    """One condition family of a claim (a platform × a source × an η, each run counted once):
    `HOLDS` in every run, `FAILS` in none, `MIXED` in some; chaotic runs are left out, and where
    they are more than half, the family is `CHAOTIC`.  k of n: the runs it holds in."""
    chaotic = chaotic or [False] * len(ok)
    keep = [bool(x) for x, c in zip(ok, chaotic) if not c]
    k, n, c = sum(keep), len(keep), len(ok) - len(keep)
    word = CHAOTIC if 2 * n < len(ok) else HOLDS if k == n else FAILS if k == 0 else MIXED
    return dict(word=word, k=k, n=n, chaotic=c)


def family_of_pis(pis: list, active: list | None = None, chaotic: list | None = None) -> dict:
    """A family whose claim is "adaptation cuts this index": `HOLDS` where the `verdict` is
    `HELPS` (the one threshold), `MIXED` where the seeds disagree in sign, else `FAILS`; k of n
    counts the seeds with PI > 0, the chaotic ones left out."""
    out = family([x is not None and np.isfinite(x) and x > 0 for x in pis], chaotic)
    word = verdict(pis, active, chaotic)
    out["effect_word"] = word
    if out["word"] != CHAOTIC:
        out["word"] = HOLDS if word == HELPS else MIXED if out["word"] == MIXED else FAILS
    return out


def claim(families: dict, axes: tuple) -> dict:
    """A claim's verdict from its condition families ({key: `family`}, each key a tuple with
    one value per name of `axes`): `HOLDS` where every family holds, `FAILS` where every one
    does not, "depends on X" where two families differing only in axis X are one `HOLDS` and
    the other `FAILS` (the pairs in `depends`), else `MIXED`.  Chaotic families decide nothing
    (every family chaotic: `CHAOTIC`).  k of n: the families that hold."""
    words = {key: f["word"] for key, f in families.items()}
    decided = {key: w for key, w in words.items() if w != CHAOTIC}
    k, n = sum(w == HOLDS for w in decided.values()), len(decided)
    pairs = {}
    for a, b in ((a, b) for a in decided for b in decided if decided[a] == HOLDS):
        diff = [i for i, (x, y) in enumerate(zip(a, b)) if x != y]
        if decided[b] == FAILS and len(diff) == 1:
            pairs.setdefault(axes[diff[0]], (a[diff[0]], b[diff[0]]))
    if not decided:
        word = CHAOTIC
    elif k == n:
        word = HOLDS
    elif k == 0 and all(w == FAILS for w in decided.values()):
        word = FAILS
    elif pairs:
        word = "depends on " + " and ".join(pairs)
    else:
        word = MIXED
    depends = {x: dict(holds=h, fails=f) for x, (h, f) in pairs.items()}
    rows = [dict(condition=", ".join(key), **f) for key, f in families.items()]
    return dict(verdict=word, k=k, n=n, holds=word == HOLDS, depends=depends, families=rows)
