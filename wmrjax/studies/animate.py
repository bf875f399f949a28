"""`wmrjax animate RUN_DIR`: watch a run that `wmrjax run` wrote, with no re-simulation.

Left, the robot drawn to scale in the plane (docs/MODEL.md §Plant): the axle midpoint A = (x, y)
that the controller tracks, the body and its two wheels (radius R at ±L along the axle), the
heading θ, and the centre of mass a ahead of A where a ≠ 0; with the reference point q_r(k) and
path, and the robot's trace.  The view follows the robot in a window of `window` metres (0: the
whole path).  Right, e_tr(t) (Eq. 63), the commanded against measured u and ω, and the gains
K(t) when they adapt (Eq. 30–40), each with a moving time cursor.

Frame f shows the last sample at or before t = f · speed / fps, so the movie plays at
`speed` × real time with `fps` frames a second.  GIF through Pillow, MP4 through ffmpeg: the
binary of the `video` extra (imageio-ffmpeg), else one on the PATH.
"""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
from pathlib import Path

import numpy as np

from .. import io, metrics, plots
from ..config import ConfigError
from .result import Result
from .run import RunResult

FORMATS = ("gif", "mp4")


def check(out: Path, fps: int, speed: float, window: float) -> None:
    """Refuse bad options in one line, before anything is read or drawn."""
    io.check_figure(out, "--out", FORMATS)
    if Path(out).suffix.lower() == ".mp4" and ffmpeg() is None:
        raise ConfigError(
            f"--out {out}: MP4 needs ffmpeg: pip install 'wmrjax[video]' (or put ffmpeg on the "
            "PATH), or write a .gif instead"
        )
    if not (isinstance(fps, int) and 1 <= fps <= 60):
        raise ConfigError(f"--fps {fps}: expected an integer from 1 to 60")
    if not (np.isfinite(speed) and speed > 0):
        raise ConfigError(f"--speed {speed}: expected a positive number (1 = real time)")
    if not (np.isfinite(window) and window >= 0):
        raise ConfigError(f"--window {window}: expected metres ≥ 0 (0: the whole path)")


def ffmpeg() -> str | None:
    """The ffmpeg binary: the `video` extra's (imageio-ffmpeg), else the PATH's, else None."""
    try:
        import imageio_ffmpeg  # the optional `video` extra
    except ImportError:
        return shutil.which("ffmpeg")
    return imageio_ffmpeg.get_ffmpeg_exe()


MAX_FRAMES = 20_000  # about 33 minutes at 10 frames a second


def check_frames(run: RunResult, fps: int, speed: float) -> None:
    """Refuse a movie of more than MAX_FRAMES frames (a tiny --speed), before any is drawn."""
    t = np.asarray(run.log["t"], float)
    n = (t[-1] - t[0]) * fps / speed + 1
    if not n <= MAX_FRAMES:
        least = (t[-1] - t[0]) * fps / (MAX_FRAMES - 1)
        raise ConfigError(
            f"--speed {speed}: {n:.3g} frames of a {t[-1] - t[0]:g} s run at {fps} fps "
            f"(expected at most {MAX_FRAMES}: --speed {least:.3g} or more)"
        )


def frame_samples(t: np.ndarray, fps: int, speed: float) -> np.ndarray:
    """The log sample each frame shows: frame f is at t = f · speed / fps, and shows the last
    sample at or before it."""
    Ts = float(t[1] - t[0]) if len(t) > 1 else 1.0
    n = int(np.floor((t[-1] - t[0]) * fps / speed + 1e-9)) + 1
    times = t[0] + np.arange(n) * speed / fps
    return np.clip(np.floor((times - t[0]) / Ts + 1e-9).astype(int), 0, len(t) - 1)


def outline(pose, L: float, R: float) -> dict:
    """The body and wheel polygons and the heading segment in the plane, for pose (x, y, θ):
    body a square of side 2L centred on A, wheels 2R long at ±L along the axle."""
    x, y, th = pose
    c, s = np.cos(th), np.sin(th)
    rot = np.array([[c, -s], [s, c]])

    def place(pts):
        return np.asarray(pts) @ rot.T + (x, y)

    w = 0.35 * R  # wheel width
    body = [(-L, -(L - w)), (L, -(L - w)), (L, L - w), (-L, L - w)]
    wheels = [[(-R, side * L - w), (R, side * L - w), (R, side * L + w), (-R, side * L + w)]
              for side in (1, -1)]  # fmt: skip
    return dict(
        body=place(body),
        wheels=[place(wh) for wh in wheels],
        heading=place([(0, 0), (1.4 * L, 0)]),
    )


def _side_panels(side: list, log: dict, adaptive: bool) -> list:
    """e_tr, u and ω (commanded and measured) and, when adaptive, K / K(0) against t, one
    panel each; the time cursor of each panel."""
    t, s, v_c, K, e = (log[k] for k in ("t", "s", "v_c", "K", "e_tr"))
    series = [
        ("$e_{tr}$ [m]", [(e, "k", "")]),
        ("u [m/s]", [(v_c[:, 0], "C0", "commanded"), (s[:, 3], "C1", "measured")]),
        (r"$\omega$ [rad/s]", [(v_c[:, 1], "C0", "commanded"), (s[:, 4], "C1", "measured")]),
    ]
    if adaptive:
        names = plots.gain_names(K.shape[1])
        series.append(
            ("K / K(0)", [(K[:, i] / K[0, i], f"C{i + 2}", n) for i, n in enumerate(names)])
        )
    cursors = []
    for axi, (name, lines) in zip(side, series):
        for y, color, lab in lines:
            axi.plot(t, y, color=color, lw=1, label=lab or None)
        axi.set_ylabel(name, fontsize=9)
        axi.tick_params(labelsize=8)
        if len(lines) > 1:
            axi.legend(fontsize=7, loc="upper right", ncol=len(lines))
        cursors.append(axi.axvline(t[0], color="C3", lw=1))
    for axi in side[:-1]:
        axi.tick_params(labelbottom=False)
    side[-1].set_xlabel("t [s]")
    return cursors


def _figure(run: dict, window: float):
    from matplotlib.figure import Figure
    from matplotlib.patches import Polygon

    log, cfg = metrics.unwrap_log(run.log), run.config
    t, s, q_r = (log[k] for k in ("t", "s", "q_r"))
    e = log["e_tr"]
    rb = cfg["robot"]
    L, R, a = rb["half_axle"], rb["wheel_radius"], rb["com_offset"]
    adaptive = bool(cfg["adaptation"]["enabled"]) and cfg["controller"]["type"] != "dynamic_nn"
    rows = 4 if adaptive else 3
    fig = Figure(figsize=(10, 5.6), dpi=72)
    gs = fig.add_gridspec(rows, 2, width_ratios=(1.25, 1))
    ax = fig.add_subplot(gs[:, 0])
    side = [fig.add_subplot(gs[i, 1]) for i in range(rows)]
    ax.plot(q_r[:, 0], q_r[:, 1], "k--", lw=1, label="reference path")
    (trace,) = ax.plot([], [], "C0", lw=1.5, label="robot (A)")
    (ref_pt,) = ax.plot([], [], "kx", ms=8, mew=2, label="reference point")
    body = Polygon(np.zeros((4, 2)), closed=True, fc="C0", alpha=0.35, ec="C0")
    wheels = [Polygon(np.zeros((4, 2)), closed=True, fc="k") for _ in range(2)]
    for p in (body, *wheels):
        ax.add_patch(p)
    (head,) = ax.plot([], [], "C3", lw=2)
    (com,) = ax.plot([], [], "o", color="C1", ms=4, label="centre of mass" if a else None)
    ax.set(xlabel="x [m]", ylabel="y [m]", aspect="equal")
    pad = max(0.5, 2 * L)
    xy = np.concatenate([s[:, :2], q_r[:, :2]])
    xy = xy[np.isfinite(xy).all(1)]  # a diverged run's samples are not finite
    full = (
        (xy[:, 0].min() - pad, xy[:, 0].max() + pad),
        (xy[:, 1].min() - pad, xy[:, 1].max() + pad),
    )
    if not window:
        ax.set(xlim=full[0], ylim=full[1])
    fig.legend(*ax.get_legend_handles_labels(), loc="lower left", ncol=4, fontsize=8,
               frameon=False)  # below the plane, where nothing moves  # fmt: skip
    cursors = _side_panels(side, log, adaptive)
    title = fig.suptitle("")
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    moving = [trace, ref_pt, body, *wheels, head, com, *cursors, title]
    for artist in moving:
        artist.set_animated(True)  # drawn per frame, over the static background
    view = {"centre": None}

    def draw(k: int) -> bool:
        """Set every moving artist to sample k; True if the view moved (the background, with
        the plane's ticks, must then be drawn again)."""
        o = outline(s[k, :3], L, R)
        body.set_xy(o["body"])
        for p, w in zip(wheels, o["wheels"]):
            p.set_xy(w)
        head.set_data(*o["heading"].T)
        cx, cy = s[k, 0] + a * np.cos(s[k, 2]), s[k, 1] + a * np.sin(s[k, 2])
        com.set_data([cx] if a else [], [cy] if a else [])
        trace.set_data(s[: k + 1, 0], s[: k + 1, 1])
        ref_pt.set_data([q_r[k, 0]], [q_r[k, 1]])
        for c in cursors:
            c.set_xdata([t[k], t[k]])
        title.set_text(f"{Path(run.source).name}: t = {t[k]:5.2f} s, e_tr = {e[k]:.3f} m")
        c = view["centre"]
        here = s[k, :2] if np.isfinite(s[k, :2]).all() else None  # None: diverged, keep the view
        if c is not None and (here is None or not window or np.max(np.abs(here - c)) <= window / 4):
            return False
        view["centre"] = c = (xy[0] if here is None else here).copy()  # the view jumps to the robot
        if window:
            ax.set(xlim=(c[0] - window / 2, c[0] + window / 2),
                   ylim=(c[1] - window / 2, c[1] + window / 2))  # fmt: skip
        return True

    return fig, draw, moving, s


def frames(run: dict, samples, window: float):
    """Yield (pose, RGB array) per frame.  The static parts (the side panels' curves, the
    reference path, the axes) are drawn once per view and copied; each frame restores them and
    draws only the moving artists (the robot, its trace, the cursors)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig, draw, moving, s = _figure(run, window)
    canvas = FigureCanvasAgg(fig)
    background = None
    for k in samples:
        if draw(int(k)) or background is None:
            canvas.draw()  # animated artists are left out
            background = canvas.copy_from_bbox(fig.bbox)
        canvas.restore_region(background)
        for artist in moving:
            fig.draw_artist(artist)
        yield (
            tuple(float(x) for x in s[int(k), :3]),
            np.asarray(canvas.buffer_rgba())[..., :3].copy(),
        )


def _gif(images, path, fps: int):
    """GIF through pillow, every frame on the first frame's 64-colour palette (fast, and the
    colours of a plot do not change between frames)."""
    from PIL import Image

    first = Image.fromarray(images[0]).quantize(colors=64, method=Image.Quantize.FASTOCTREE)
    rest = [
        Image.fromarray(im).quantize(palette=first, dither=Image.Dither.NONE) for im in images[1:]
    ]
    first.save(path, format="GIF", save_all=True, append_images=rest, duration=1000 / fps, loop=0)


def _mp4(images, path, fps: int):
    h, w, _ = images[0].shape
    cmd = [ffmpeg(), "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24",
           "-s", f"{w}x{h}", "-r", str(fps), "-i", "-", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2",
           "-pix_fmt", "yuv420p", "-f", "mp4", str(path)]  # fmt: skip
    subprocess.run(cmd, input=b"".join(im.tobytes() for im in images), check=True)


def render(run: RunResult, out: Path, fps: int = 10, speed: float = 1.0, window: float = 4.0):
    """Write the movie (atomically) and return {frames, samples, poses}: the log sample and the
    robot's pose drawn in each frame."""
    samples = frame_samples(np.asarray(run.log["t"], float), fps, speed)
    poses, images = [], []
    for pose, im in frames(run, samples, window):
        poses.append(pose)
        images.append(im)
    save = _gif if Path(out).suffix.lower() == ".gif" else _mp4
    io.atomic_write(Path(out), lambda tmp: save(images, tmp, fps))
    return dict(frames=len(samples), samples=samples.tolist(), poses=poses)


@dataclasses.dataclass(frozen=True, kw_only=True)
class AnimateResult(Result):
    """`wmrjax animate`'s result: the movie (`workdir`, a file) and what it shows."""

    frames: int
    samples: list  # the log sample drawn in each frame
    poses: list  # the robot's pose in each frame
    seconds: float  # of the run
    fps: int
    speed: float


def run(spec: RunResult, workdir: Path, fps: int = 10, speed: float = 1.0, window: float = 4.0):
    """`wmrjax animate`: spec is the run folder (`RunResult.read`); workdir the movie file."""
    res = render(spec, workdir, fps=fps, speed=speed, window=window)
    t = spec.log["t"]
    return AnimateResult(workdir=Path(workdir), seconds=float(t[-1] - t[0]), fps=fps, speed=speed,
                         **res)  # fmt: skip


def report(res: AnimateResult) -> str:
    play = res.frames / res.fps
    return (
        f"wrote {res.workdir}: {res.frames} frames at {res.fps} fps, {play:.1f} s of "
        f"playback for {res.seconds:.1f} s of run ({res.speed:g}× real time)"
    )
