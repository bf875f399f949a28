"""Speed ideas of issue 13 tried without changing the package: each patches one piece in this
process only, then times the 1024-member, 200-period sweep of `run.time_sweep` (best of 5) in
float32 and float64.  Alternate the variants in fresh processes to see past the machine's noise:

    for v in base "unroll 10" elementwise flat-adam base "unroll 10" elementwise flat-adam; do
        python benchmarks/experiments.py $v; done

- `base`: the package as it is;
- `unroll K`: `lax.scan(..., unroll=K)` over the substeps of `platform.period`;
- `elementwise`: the network's `eqx.nn.Linear` layers as multiply-and-sum instead of `dot`;
- `flat-adam`: Adam on the network's weights raveled into one vector (one pass, not four).
What they did is in benchmarks/RESULTS.md ("Ideas tested for speed").
"""

from __future__ import annotations

import functools
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def patch(variant: list[str]) -> None:
    import equinox as eqx
    import jax
    import jax.numpy as jnp

    import wmrjax.platform

    if variant[0] == "unroll":

        class Lax:  # jax.lax, but its scan unrolled K times (platform.period's substeps)
            scan = staticmethod(functools.partial(jax.lax.scan, unroll=int(variant[1])))

            def __getattr__(self, name):
                return getattr(jax.lax, name)

        wmrjax.platform.lax = Lax()
    elif variant[0] == "elementwise":

        def call(self, x, *, key=None):
            y = jnp.sum(self.weight * x[None, :], axis=-1)
            return y if self.bias is None else y + self.bias

        eqx.nn.Linear.__call__ = call
    elif variant[0] == "flat-adam":
        from jax.flatten_util import ravel_pytree

        import wmrjax.direct_model as dm

        make = dm.adam

        def adam(lr, **kw):  # one Adam over all the weights as one flat vector
            inner = make(lr, **kw)

            def init(params):
                return inner.init(ravel_pytree(params)[0])

            def update(g, state, params=None):
                flat, unravel = ravel_pytree(g)
                u, state = inner.update(flat, state)
                return unravel(u), state

            return dm.optax.GradientTransformation(init, update)

        dm.adam = adam
    elif variant[0] != "base":
        raise SystemExit(f"experiments.py: unknown variant {' '.join(variant)!r}")


def main(argv=None) -> int:
    variant = (argv if argv is not None else sys.argv[1:]) or ["base"]
    variant = " ".join(variant).split()
    import wmrjax

    wmrjax.setup()
    patch(variant)
    sys.path.insert(0, str(HERE))
    import run as bench

    for dtype in ("float32", "float64"):
        r = bench.time_sweep(dtype, 1024, 200, repeats=5)
        row = dict(variant=" ".join(variant), dtype=dtype, compile_s=r["compile_s"])
        print(json.dumps(dict(row, periods_per_s=r["periods_per_s"])))
    return 0


if __name__ == "__main__":
    sys.exit(main())
