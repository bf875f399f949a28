"""The studies: each command of the CLI as `run(spec, workdir) -> Result`, which writes its own
files, and `report(Result) -> str`, what the command prints.  Each module's `<Study>Result`
(`result.Result`) holds its record's fields; it is written one way and read back one way.

| spec | studies |
|---|---|
| a `Config` | `run`, `table1`, `jacobians`, `tune`, `transfer` |
| `sweep.Sweep`, `calibrate.Calibration`, `robustness.Robustness` | each its own |
| a `study.Study` (the cache of their runs) | `figures`, `claims` |
| `identify_settings.ExciteSection`, `identify_settings.IdentifySpec` | `excite`, `identify` |
| `predict.PredictSpec`, `compare.CompareSpec`, `report.ReportSpec` | each its own |
| a `run.RunResult` (a run folder read back) | `animate` |
"""
