"""A Pioneer 3-DX-like robot in MuJoCo: the reference outside plant (`--plant mujoco`, the
optional extra `wmrjax[mujoco]`; docs/PLANTS.md).

The body is a 9 kg base ([plant] mass; the Pioneer 3-DX's weight, its 195 mm wheels and half
track 0.165 m as configs/table1_pioneer3dx.toml cites them) on two wheels on hinge joints, a
frictionless rear caster sphere, and floor friction.  Its firmware, as a Pioneer's: the command
clipped to [plant] u_max and w_max (the Pioneer 3 manual's 1.2 m/s and 300°/s), turned into
wheel rates ω_R,L = (u ± L ω)/R, and a per-wheel PI velocity loop: its P part τ = k (ω_set' − ω)
at the physics rate (1 kHz), MuJoCo's own velocity actuators with each wheel's torque clipped
to [plant] torque_limit, and its I part once a period, ω_set' = ω_set + k_i ∫ (ω_set − ω) dt
(bounded so that it never asks for more than the torque limit): a period is one `mj_step`.
The loop's gains and the torque limit are assumptions (stated, and sweepable).  It measures
the axle midpoint's pose and (u, ω) in the robot's frame, with optional Gaussian noise.
"""

from __future__ import annotations

import math

import numpy as np

from .config import toml_text

L, R = 0.165, 0.0975  # half the wheel separation, the wheel radius [m] (the Pioneer 3-DX's)
CASTER = 0.04  # the caster sphere's radius [m], 0.2 m behind the axle
WHEEL_MASS, CASTER_MASS = 0.5, 0.2  # [kg]; the base is the rest of [plant] mass


def mjcf(mass: float, torque: float, gain: float, timestep: float) -> str:
    """The robot's MJCF: a base box (its origin the axle midpoint), two wheels, a caster."""
    base = mass - 2 * WHEEL_MASS - CASTER_MASS
    wheel = (
        '<body name="wheel_{side}" pos="0 {y} 0"><joint name="{side}" type="hinge" axis="0 1 0"'
        ' damping="0.001"/><geom type="cylinder" size="{R} 0.02" euler="90 0 0" mass="{m}"'
        ' friction="1.0 0.005 0.0001"/></body>'
    )
    wheels = "".join(
        wheel.format(side=s, y=y, R=R, m=WHEEL_MASS) for s, y in (("left", L), ("right", -L))
    )
    actuators = "".join(
        f'<velocity name="{s}" joint="{s}" kv="{gain}" forcelimited="true" '
        f'forcerange="{-torque} {torque}"/>'
        for s in ("left", "right")
    )
    return f"""<mujoco model="pioneer3dx-like">
  <option timestep="{timestep}" integrator="implicitfast"/>
  <worldbody>
    <geom name="floor" type="plane" size="100 100 0.1" friction="1.0 0.005 0.0001"/>
    <body name="base" pos="0 0 {R}">
      <freejoint name="base"/>
      <geom name="chassis" type="box" size="0.21 0.16 0.08" pos="-0.05 0 0.1" mass="{base}"/>
      <geom name="caster" type="sphere" size="{CASTER}" pos="-0.2 0 {CASTER - R}"
            mass="{CASTER_MASS}" condim="1" priority="1"/>
      {wheels}
    </body>
  </worldbody>
  <actuator>{actuators}</actuator>
</mujoco>"""


class MujocoRobot:
    """The plant protocol (`plant.Plant`) on a MuJoCo model of the robot."""

    name = "mujoco"

    def __init__(self, cfg):
        import mujoco

        self.mj, p = mujoco, cfg.plant
        self.p = p
        self.model = mujoco.MjModel.from_xml_string(
            mjcf(p.mass, p.torque_limit, p.wheel_gain, p.timestep)
        )
        self.data = mujoco.MjData(self.model)
        self.rng = np.random.default_rng(p.seed)
        self.left, self.right = (self.model.actuator(s).id for s in ("left", "right"))
        self.wheels = [self.model.joint(s).dofadr[0] for s in ("left", "right")]
        self.integral = np.zeros(2)

    def reset(self, pose):
        self.mj.mj_resetData(self.model, self.data)
        self.integral = np.zeros(2)
        x, y, th = (float(v) for v in pose)
        self.data.qpos[:7] = [x, y, R, math.cos(th / 2), 0.0, 0.0, math.sin(th / 2)]
        self.mj.mj_forward(self.model, self.data)
        return self.measure()

    def apply(self, v_c, Ts: float):
        u = float(np.clip(v_c[0], -self.p.u_max, self.p.u_max))
        w = float(np.clip(v_c[1], -self.p.w_max, self.p.w_max))
        target = np.array([u - L * w, u + L * w]) / R  # (left, right) wheel rates
        err = target - self.data.qvel[self.wheels]
        bound = self.p.torque_limit / self.p.wheel_gain  # the I part asks no more than τ_max
        self.integral = np.clip(self.integral + err * Ts, -bound / self.p.wheel_integral,
                                bound / self.p.wheel_integral)  # fmt: skip
        setpoint = target + self.p.wheel_integral * self.integral
        self.data.ctrl[self.left], self.data.ctrl[self.right] = setpoint
        self.mj.mj_step(self.model, self.data, nstep=max(1, round(Ts / self.p.timestep)))
        return self.measure()

    def measure(self):
        """(pose (x, y, θ) of the axle midpoint, (u, ω) in the robot's frame), noise added."""
        q, v = self.data.qpos, self.data.qvel
        w, z = q[3], q[6]
        qx, qy = q[4], q[5]
        th = math.atan2(2 * (w * z + qx * qy), 1 - 2 * (qy * qy + z * z))
        u = v[0] * math.cos(th) + v[1] * math.sin(th)  # the free joint's linear velocity: world
        omega = v[5]  # its angular velocity: the base's frame, z up
        vel = np.array([u, omega]) + self.rng.normal(size=2) * np.asarray(self.p.noise)
        return np.array([q[0], q[1], th]), vel


SPIN_RATES = (0.1, 0.2, 0.3, 0.5, 1.0, 2.0, 4.0)  # [rad/s] of the spin test


def turning_resistance(cfg, rates=SPIN_RATES, u: float = 0.0) -> np.ndarray:
    """The spin test: the torque the floor resists a steady turn with.  The robot is held at
    (u, ω) for 3 s by a stiff wheel loop (k = 5 N m s/rad, no torque limit); the wheels' mean
    torques over the last second, on Eq. 24's ω axis, L (τ_r − τ_l)/R, are what the floor
    takes.  Rows (ω reached [rad/s], torque [N m], the wheels' turn rate R (φ̇_r − φ̇_l)/(2L)
    [rad/s]: more than ω where they slip), one per rate."""
    import mujoco

    p = cfg.plant
    model = mujoco.MjModel.from_xml_string(mjcf(p.mass, 1e6, 5.0, p.timestep))
    data = mujoco.MjData(model)
    left, right = model.actuator("left").id, model.actuator("right").id
    steps, out = round(3.0 / p.timestep), []
    for w in rates:
        mujoco.mj_resetData(model, data)
        data.qpos[:7] = [0.0, 0.0, R, 1.0, 0.0, 0.0, 0.0]
        data.ctrl[left], data.ctrl[right] = (u - L * w) / R, (u + L * w) / R
        tau = []
        for k in range(steps):
            mujoco.mj_step(model, data)
            if k >= steps * 2 // 3:
                tau.append(data.actuator_force[[left, right]].copy())
        tl, tr = np.mean(tau, 0)
        wl, wr = (data.qvel[model.joint(j).dofadr[0]] for j in ("left", "right"))
        out.append((float(data.qvel[5]), L * (tr - tl) / R, float(R * (wr - wl) / (2 * L))))
    return np.asarray(out)


def scrub_fit(rows: np.ndarray) -> tuple[float, float]:
    """(T_t, ω_t) of the `pi` platform's scrub, T_t tanh(ω/ω_t), least squares on the spin
    test's rows: T_t in closed form for each ω_t of a log-spaced grid, the best pair kept."""
    w, T = rows[:, 0], rows[:, 1]  # the first two columns
    best = (np.inf, 0.0, 1.0)
    for w_t in np.geomspace(0.01, 10.0, 601):
        g = np.tanh(w / w_t)
        c = float(g @ T / (g @ g))
        best = min(best, (float(np.sum((c * g - T) ** 2)), c, float(w_t)))
    return best[1], best[2]


def spec_platform(cfg, scrub: tuple[float, float]) -> str:
    """The robot as the `pi` platform, from its own MJCF and [plant] (an oracle: what a model
    built from the plant's drawings and its firmware's settings holds, where `wmrjax identify`
    sees only a log), with the spin test's `scrub`: a platform file for `--platform`.  Each
    wheel's spin inertia I_w joins Eq. 25's diagonal as 2 I_w/R² (m) and 2 I_w L²/R² (I_c)."""
    import mujoco

    p = cfg.plant
    model = mujoco.MjModel.from_xml_string(mjcf(p.mass, p.torque_limit, p.wheel_gain, p.timestep))
    data = mujoco.MjData(model)
    data.qpos[:7] = [0.0, 0.0, R, 1.0, 0.0, 0.0, 0.0]
    mujoco.mj_forward(model, data)
    com, I_c = data.subtree_com[1], 0.0
    for b in range(1, model.nbody):  # about the vertical through the centre of mass
        rot = data.ximat[b].reshape(3, 3)
        r = data.xipos[b] - com
        I_c += (rot @ np.diag(model.body_inertia[b]) @ rot.T)[2, 2] + model.body_mass[b] * (
            r[0] ** 2 + r[1] ** 2
        )
    I_w = float(model.body_inertia[model.body("wheel_left").id][2])
    m = float(np.sum(model.body_mass[1:]))
    robot = dict(mass=m + 2 * I_w / R**2, inertia=float(I_c) + 2 * I_w * L**2 / R**2,
                 com_offset=float(com[0]), wheel_radius=R, half_axle=L,
                 torque_limit=p.torque_limit, scrub=tuple(scrub))  # fmt: skip
    loop = dict(
        coordinates="wheel", kp=(p.wheel_gain,) * 2, kd=(0.0, 0.0), integral=p.wheel_integral
    )
    return (
        "# The MuJoCo robot as the pi platform, from its MJCF and [plant] (an oracle for\n"
        "# identification), the scrub from the spin test (mujoco_plant.turning_resistance).\n"
        + toml_text(
            dict(
                platform=dict(kind="pi", u_max=p.u_max, w_max=p.w_max),
                robot=robot,
                velocity_loop=loop,
            )
        )  # fmt: skip
    )
