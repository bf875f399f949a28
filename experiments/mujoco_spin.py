"""The MuJoCo robot's spin test and its `pi` platform file (an oracle for identification).

    python experiments/mujoco_spin.py [OUT.toml]

prints the torque the floor resists each steady turn with, the scrub fitted to it
(the wheels' own turn rate beside it: their slip, which the pi platform does not model), and
writes the robot as the pi platform (default results/mujoco_pi.toml), for
`wmrjax predict --platform OUT.toml` or `wmrjax run --platform OUT.toml`."""

import sys
from pathlib import Path

from wmrjax import config, io
from wmrjax.mujoco_plant import scrub_fit, spec_platform, turning_resistance

ROOT = Path(__file__).resolve().parents[1]
cfg = config.load(ROOT / "configs" / "table1_pioneer3dx.toml")
rows = turning_resistance(cfg)
print("| ω reached [rad/s] | torque [N m] | the wheels' turn rate [rad/s] |\n|---|---|---|")
for w, T, w_wheels in rows:
    print(f"| {w:.4g} | {T:.4g} | {w_wheels:.4g} |")
T_t, w_t = scrub_fit(rows)
print(f"scrub: T_t = {T_t:.4g} N m, ω_t = {w_t:.4g} rad/s (T_t tanh(ω/ω_t), least squares)")
out = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "results" / "mujoco_pi.toml"
io.write_text(out, spec_platform(cfg, (T_t, w_t)))
print(f"wrote {out}")
