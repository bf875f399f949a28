"""The studies: each command of the CLI as `run(spec, workdir) -> Result`, which writes its own
files, and `report(Result) -> str`, what the command prints.

| study | module | spec |
|---|---|---|
| one run | `run` | a `Config` |
| Table 1 and its η study | `table1` | a `Config` |
| the Jacobian sources compared | `jacobians` | a `Config` |
| sweeps | `sweep` | a `sweep.Sweep` |
| the paper's figures and claims | `figures`, `claims` (over `study.Study`) | a `Study` |
| differentiable tuning | `tune` | a `Config` |
| robustness | `robustness` | a `robustness.Robustness` |
"""
