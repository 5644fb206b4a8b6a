"""The mechanism moving: an animation of a run folder, drawn to scale (GIF, or MP4 with ffmpeg).

Left panel, to scale in metres: the platform line with the two actuator pivots ``d`` apart,
both actuators as telescoping links (the fixed actuator body of length ``lm`` from its
pivot, shaded by how much of its stroke [l_min, l_max] the link uses, and the sliding rod
to the gripper), the gripper and the set-point, the desired path and the travelled trace,
the force on each actuator as an arrow beside its link (pointing to the gripper: the
actuator pushes), and
the time, path deviation and the run's real-time factor in a corner. Right panel: a window
of a few millimetres around the gripper (the deviation is 2 mm on a 100 mm path, invisible
at full scale) with the desired curve, the set-point and the trace.

Frames are recorded rows, decimated: frame k shows the latest row at or before
t0 + k * speed / fps, never an interpolation. The mechanism's pose is the core forward
kinematics of the recorded l1, l2 with the run's own robot constants
(:mod:`ckc_fmu.analysis.rundir`). Rendering: one matplotlib figure on the Agg canvas, the
static part drawn once and the moving artists blitted over it per frame; GIF frames share
one palette and go to pillow, MP4 frames are piped raw to ``ffmpeg``.
"""
from __future__ import annotations

import math
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from ..core import bounds
from ..core.errors import CkcError, InputError, RunError
from ..core.kinematics import forward
from ..core.roles import CONTROLLER, GRIPPER, PATH, PLANT, SETPOINT
from ..core.units import MM

#: output suffix -> format
FORMATS = {".gif": "gif", ".mp4": "mp4"}
#: [s] GIF frame delays are whole centiseconds; viewers slow delays under 20 ms down
GIF_MIN_DELAY = 0.02
_FIG_SIZE, _DPI = (8.0, 4.0), 90
_FORCE_ARROW = 0.15      # [m] arrow length of the largest force drawn
_ARROW_OFFSET = 0.035    # [m] force arrows run beside their link, this far outside
_TRACE_POINTS = 2000     # at most this many points of the travelled trace per frame
_READOUT_ROOM = 0.55     # [m] room left of the mechanism for the corner readout and the colour bar
#: [pt] text sizes: readable at the default 720x360 px (8 x 4 in at 90 dpi: 1 pt = 1.25 px)
_FONT, _SMALL, _TITLE = 10.0, 9.0, 12.0


@dataclass(frozen=True)
class Geometry:
    """The drawn pose of every frame [m]: pivots (2, 2); gripper (n, 2); body_ends (n, 2, 2),
    the end of each actuator's fixed body (lm from its pivot along the link); stroke (n, 2)
    [1], the used fraction (l - l_min) / (l_max - l_min) of each link."""

    pivots: np.ndarray
    gripper: np.ndarray
    body_ends: np.ndarray
    stroke: np.ndarray


def frame_rows(t: np.ndarray, fps: float, speed: float) -> np.ndarray:
    """Indices of the recorded rows shown as frames: the latest row at or before t0 + k speed / fps."""
    dt = speed / fps
    n = int(math.floor((t[-1] - t[0]) / dt + 1e-9)) + 1
    targets = t[0] + dt * np.arange(n)
    return np.clip(np.searchsorted(t, targets + 1e-9 * dt, side="right") - 1, 0, t.size - 1)


def geometry(l1: np.ndarray, l2: np.ndarray, robot, fallback: np.ndarray) -> Geometry:
    """The pose of links l1, l2 [m] (arrays) by the core forward kinematics with ``robot``'s
    constants; a configuration the kinematics refuses (links that cannot meet) is drawn at
    the recorded gripper position ``fallback`` (n, 2) [m] instead."""
    pivots = np.array([[0.0, 0.0], [robot.d, 0.0]])
    grip = np.empty((len(l1), 2))
    for i, (a, b) in enumerate(zip(l1, l2)):
        try:
            grip[i] = forward(float(a), float(b), robot, stroke=False)
        except CkcError:
            grip[i] = fallback[i]
    vec = grip[:, None, :] - pivots[None, :, :]
    unit = vec / np.linalg.norm(vec, axis=2, keepdims=True)
    lengths = np.column_stack([l1, l2])
    return Geometry(pivots, grip, pivots[None] + robot.lm * unit,
                    (lengths - robot.l_min) / (robot.l_max - robot.l_min))


def gif_delay(fps: float) -> int:
    """The GIF frame delay [ms] for ``fps``: whole centiseconds, nearest to 1000 / fps."""
    return 10 * max(1, round(100.0 / fps))


@dataclass(frozen=True)
class Animation:
    """What :func:`animate` wrote: path, format, frames, frame delay [ms], size (w, h) [px],
    and the largest distance [m] between the drawn and the recorded gripper position."""

    path: Path
    format: str
    frames: int
    delay_ms: float
    size: tuple[int, int]
    kinematics_gap: float


def format_of(path: Path) -> str:
    """'gif' or 'mp4' from the suffix; InputError naming the path otherwise (or without ffmpeg)."""
    fmt = FORMATS.get(Path(path).suffix.lower())
    if fmt is None:
        raise InputError(f"{path}: unknown animation format {Path(path).suffix or '(no suffix)'!r}; "
                         f"expected {' or '.join(FORMATS)}")
    if fmt == "mp4" and shutil.which("ffmpeg") is None:
        raise InputError(f"{path}: writing .mp4 needs an ffmpeg on the PATH (none found); write a .gif instead")
    return fmt


def animate(run, out: Path, fps: float = 25.0, speed: float = 1.0, trail: Optional[float] = None) -> Animation:
    """Write the animation of a :class:`~ckc_fmu.analysis.rundir.Run` to ``out`` (.gif or .mp4).

    fps : frames per second of playback [1/s]; speed : simulated seconds per played second
    [1]; trail : [s] length of the travelled trace shown (None: all of it so far).
    """
    out = Path(out)
    fmt = format_of(out)
    if not (fps > 0 and speed > 0 and math.isfinite(fps) and math.isfinite(speed)):
        raise InputError(f"--fps {fps!r}, --speed {speed!r}: expected positive numbers")
    bounds.finite("--fps", fps, *bounds.FPS_RANGE, unit="frames/s", what="a frame rate")
    if fmt == "gif" and 1.0 / fps < GIF_MIN_DELAY - 1e-12:
        raise InputError(f"--fps {fps:g}: a GIF plays at most {1 / GIF_MIN_DELAY:g} frames per second "
                         "(delays are centiseconds, viewers slow shorter ones down); lower --fps or write .mp4")
    span = run.time[-1] - run.time[0]
    bounds.check_count("--fps, --speed", span * fps / speed + 1, bounds.MAX_FRAMES,
                       f"the number of frames of the {span:g} s run (duration x fps / speed + 1)",
                       "fewer frames: a higher --speed or a lower --fps")
    scene = Scene(run, frame_rows(run.time, fps, speed), trail, speed)
    frames = (scene.render(k) for k in range(scene.count))
    if fmt == "gif":
        delay = gif_delay(fps)
        write_gif(frames, out, delay)
    else:
        delay = 1000.0 / fps
        write_mp4(frames, out, fps, scene.size)
    return Animation(out, fmt, scene.count, delay, scene.size, scene.kinematics_gap)


def animate_run(run_dir, out_file=None, resolve_model=None, **opts) -> Animation:
    """Animate the run folder ``run_dir`` into ``out_file`` (default ``run_dir/animation.gif``);
    ``opts``: fps, speed, trail as for :func:`animate`. For ``ckc-fmu run --animate``."""
    from .rundir import load

    run = load(run_dir, resolve_model)
    return animate(run, Path(out_file) if out_file else Path(run_dir) / "animation.gif", **opts)


def write_gif(frames, out: Path, delay_ms: int) -> None:
    """RGBA frames (h, w, 4 uint8 arrays) as a looping GIF; one palette, made from the first
    frame (it holds the whole colour bar), for all frames, which are converted as pillow
    writes them (only the palette-indexed frames are kept)."""
    from PIL import Image

    frames = iter(frames)
    first = Image.fromarray(next(frames)[:, :, :3])
    palette = first.quantize(colors=255, method=Image.Quantize.FASTOCTREE)

    def indexed(im):
        return im.quantize(palette=palette, dither=Image.Dither.NONE)

    rest = (indexed(Image.fromarray(f[:, :, :3])) for f in frames)
    try:
        indexed(first).save(out, save_all=True, append_images=rest, duration=delay_ms, loop=0, optimize=False)
    except OSError as exc:
        raise InputError(f"{out}: cannot write the animation ({exc.strerror or exc})") from None


def write_mp4(frames, out: Path, fps: float, size: tuple[int, int]) -> None:
    """RGBA frames piped raw to ffmpeg (H.264 or its default MP4 encoder, yuv420p)."""
    w, h = size
    cmd = [shutil.which("ffmpeg") or "ffmpeg", "-y", "-loglevel", "error", "-f", "rawvideo",
           "-pix_fmt", "rgba", "-s", f"{w}x{h}", "-r", f"{fps:g}", "-i", "-", "-pix_fmt", "yuv420p", str(out)]
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        for rgba in frames:
            proc.stdin.write(np.ascontiguousarray(rgba).tobytes())
        proc.stdin.close()
    except BrokenPipeError:
        pass
    err = proc.stderr.read().decode(errors="replace").strip()
    if proc.wait() != 0:
        why = err.splitlines()[-1] if err else f"exit status {proc.returncode}"
        raise RunError(f"ffmpeg failed writing {out}: {why}")


# ---------------------------------------------------------------------------------------------
# the scene: one figure, static background drawn once, moving artists blitted per frame

class Scene:
    """The figure of a run's animation; :meth:`update` poses frame k, :meth:`render` draws it.

    run : :class:`~ckc_fmu.analysis.rundir.Run`; rows : recorded row of each frame;
    trail : [s] trace length (None: all); speed : playback speed, shown in the corner.
    """

    def __init__(self, run, rows: np.ndarray, trail: Optional[float], speed: float) -> None:
        from .metrics import extended

        self.run, self.rows, self.trail, self.speed = run, np.asarray(rows), trail, speed
        self.t = run.time
        self.x, self.y = (run.column(PLANT.name, n) for n in GRIPPER)
        xy = np.column_stack([self.x, self.y])[self.rows]
        self.geo = geometry(run.column(PLANT.name, "l1")[self.rows], run.column(PLANT.name, "l2")[self.rows],
                            run.robot, xy)
        #: [m] largest distance between the drawn gripper and the recorded one: ~1e-12 m when the
        #: constants are the plant's; more means they are not (an older run's --set, hardware)
        self.kinematics_gap = float(np.nanmax(np.hypot(*(self.geo.gripper - xy).T)))
        self.dev = np.atleast_1d(extended(run.trajectory).distance_to_curve(xy[:, 0], xy[:, 1]))
        self.setpoint = self._setpoints()
        self.err = np.hypot(*(self.geo.gripper - self.setpoint).T)
        self.forces = self._forces()
        self.curve = np.asarray(run.trajectory.curve_points(1500))
        self._build()

    @property
    def count(self) -> int:
        return int(self.rows.size)

    def _setpoints(self) -> np.ndarray:
        """(n, 2) [m]: the recorded set-point, else the trajectory's at the row's time."""
        if all(self.run.has(PATH.name, n) for n in SETPOINT):
            return np.column_stack([self.run.column(PATH.name, n) for n in SETPOINT])[self.rows]
        t0 = float(self.run.info.get("start_s", self.t[0]))
        return np.array([self.run.trajectory.evaluate(self.t[i] - t0)[:2] for i in self.rows])

    def _forces(self) -> Optional[np.ndarray]:
        """(n, 2) [N] of the drawn frames, or None when the controller's forces were not recorded."""
        if not all(self.run.has(CONTROLLER.name, f) for f in CONTROLLER.outputs):
            return None
        return np.column_stack([self.run.column(CONTROLLER.name, f) for f in CONTROLLER.outputs])[self.rows]

    def _build(self) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.fig = Figure(figsize=_FIG_SIZE, dpi=_DPI)
        self.canvas = FigureCanvasAgg(self.fig)
        gs = self.fig.add_gridspec(1, 2, width_ratios=(1.25, 1.0), left=0.08, right=0.98, bottom=0.11,
                                   top=0.89, wspace=0.22)
        self.ax, self.zoom = self.fig.add_subplot(gs[0]), self.fig.add_subplot(gs[1])
        self._static()
        self._static_zoom()
        self._moving()
        self.canvas.draw()
        self.background = self.canvas.copy_from_bbox(self.fig.bbox)
        w, h = self.canvas.get_width_height()
        self.size = (int(w), int(h))

    def _static(self) -> None:
        """The mechanism's axes [m], platform, pivots, desired path, stroke colour bar, titles: drawn once."""
        from matplotlib import cm, colormaps, colors

        ax, r, geo = self.ax, self.run.robot, self.geo
        xs = np.r_[self.curve[0], geo.gripper[:, 0], 0.0, r.d]
        ys = np.r_[self.curve[1], geo.gripper[:, 1], 0.0]
        pad = 0.06
        ax.set_xlim(xs.min() - pad - _READOUT_ROOM, xs.max() + pad)
        ax.set_ylim(ys.min() - pad, max(ys.max(), 0.0) + pad)
        ax.set_aspect("equal", adjustable="box")
        ax.plot([-pad, r.d + pad], [0, 0], color="0.35", lw=3, solid_capstyle="butt")
        ax.plot(geo.pivots[:, 0], geo.pivots[:, 1], "o", color="k", ms=6, zorder=5)
        ax.plot(self.curve[0], self.curve[1], "-", color="0.6", lw=1.0, label="desired path")
        ax.set_xlabel("x [m]", fontsize=_FONT, labelpad=1)
        ax.set_ylabel("y [m]", fontsize=_FONT, labelpad=1)
        ax.grid(True, lw=0.3)
        self.cmap, self.norm = colormaps["viridis"], colors.Normalize(0.0, 100.0)
        # the colour bar in the room left of the mechanism (nothing moves there), above the readout
        x0 = ax.get_xlim()[0]
        bar = ax.inset_axes((x0 + 0.04, ax.get_ylim()[1] - 0.13, _READOUT_ROOM - 0.12, 0.03), transform=ax.transData)
        cb = self.fig.colorbar(cm.ScalarMappable(self.norm, self.cmap), cax=bar, orientation="horizontal",
                               ticks=(0, 50, 100))
        cb.set_label("stroke used [%]", fontsize=_SMALL, labelpad=1)
        bar.tick_params(labelsize=_SMALL, length=2, pad=1)
        info = self.run.info
        status = "" if info.get("completed", True) else " - stopped early (run failed)"
        self.fig.suptitle(f"{info.get('scenario', self.run.label)}{status}", fontsize=_TITLE)
        ax.set_title(f"to scale, playback x{self.speed:g}", fontsize=_FONT)
        for a in (ax, self.zoom):
            a.tick_params(labelsize=_SMALL)

    def _static_zoom(self) -> None:
        """The zoom's axes [mm about the gripper], its width from the deviations the frames show."""
        z = self.zoom
        self.half = zoom_half_width(self.dev, self.err, self.t[self.rows], self.run.trajectory.t_approach)
        z.set_xlim(-self.half, self.half)
        z.set_ylim(-self.half, self.half)
        z.set_aspect("equal", adjustable="box")
        z.plot([0], [0], "o", color="C3", ms=6, zorder=6, label="gripper")
        z.set_xlabel("x - x gripper [mm]", fontsize=_FONT, labelpad=1)
        z.set_ylabel("y - y gripper [mm]", fontsize=_FONT, labelpad=1)
        z.set_title(f"around the gripper, {2 * self.half:g} mm across", fontsize=_FONT)
        z.grid(True, lw=0.3)

    def _moving(self) -> None:
        """The artists that change per frame (animated: left out of the background)."""
        ax, z = self.ax, self.zoom
        kw = dict(animated=True)
        self.bodies = [ax.plot([], [], "-", lw=7, solid_capstyle="butt", **kw)[0] for _ in range(2)]
        self.rods = [ax.plot([], [], "-", color="0.25", lw=2.2, **kw)[0] for _ in range(2)]
        self.trace = ax.plot([], [], "-", color="C3", lw=0.9, **kw)[0]
        self.grip = ax.plot([], [], "o", color="C3", ms=5, zorder=6, **kw)[0]
        self.target = ax.plot([], [], "s", color="C0", ms=3.5, zorder=6, **kw)[0]
        self.arrows = ax.quiver(self.geo.body_ends[0, :, 0], self.geo.body_ends[0, :, 1], [0, 0], [0, 0],
                                angles="xy", scale_units="xy", scale=1.0, width=0.008, color="C1", zorder=7, **kw)
        self.text = _readout(ax, (0.02, 0.03), "bottom", self._corner_labels(), kw)
        self.zcurve = z.plot([], [], "-", color="0.6", lw=1.2, label="desired path", **kw)[0]
        self.ztrace = z.plot([], [], "-", color="C3", lw=0.9, label="travelled", **kw)[0]
        self.ztarget = z.plot([], [], "s", color="C0", ms=5, zorder=6, label="set-point", **kw)[0]
        z.legend(fontsize=_SMALL, loc="lower right", borderaxespad=0.3, handlelength=1.5, labelspacing=0.3)
        self.ztext = _readout(z, (0.03, 0.97), "top", (("deviation", "mm"), ("to set-point", "mm")), kw)
        self.artists = (*self.bodies, *self.rods, self.trace, self.grip, self.target, self.arrows, self.text,
                        self.zcurve, self.ztrace, self.ztarget, self.ztext)
        peak = 0.0 if self.forces is None else float(np.abs(self.forces).max())
        self.force_scale = _FORCE_ARROW / peak if peak > 0 else 0.0

    def update(self, k: int) -> None:
        """Pose every moving artist for frame k."""
        geo, row = self.geo, int(self.rows[k])
        g, ends = geo.gripper[k], geo.body_ends[k]
        for i in range(2):
            self.bodies[i].set_data([geo.pivots[i, 0], ends[i, 0]], [geo.pivots[i, 1], ends[i, 1]])
            self.bodies[i].set_color(self.cmap(self.norm(100.0 * geo.stroke[k, i])))
            self.rods[i].set_data([ends[i, 0], g[0]], [ends[i, 1], g[1]])
        self.grip.set_data([g[0]], [g[1]])
        self.target.set_data([self.setpoint[k, 0]], [self.setpoint[k, 1]])
        tx, ty = self._trace(row)
        self.trace.set_data(tx, ty)
        self._update_forces(k, ends, g)
        self.zcurve.set_data((self.curve[0] - g[0]) / MM, (self.curve[1] - g[1]) / MM)
        self.ztrace.set_data((tx - g[0]) / MM, (ty - g[1]) / MM)
        self.ztarget.set_data([(self.setpoint[k, 0] - g[0]) / MM], [(self.setpoint[k, 1] - g[1]) / MM])
        self.text.set_text(self._corner(k, row))
        self.ztext.set_text(f"{self.dev[k] / MM:.2f}\n{self.err[k] / MM:.2f}")

    def _trace(self, row: int) -> tuple[np.ndarray, np.ndarray]:
        first = 0 if self.trail is None else int(np.searchsorted(self.t, self.t[row] - self.trail))
        step = max(1, (row - first) // _TRACE_POINTS)
        idx = np.r_[np.arange(first, row, step), row]
        return self.x[idx], self.y[idx]

    def _update_forces(self, k: int, ends: np.ndarray, g: np.ndarray) -> None:
        if self.forces is None:
            return
        piv = self.geo.pivots
        unit = (g[None, :] - piv) / np.linalg.norm(g[None, :] - piv, axis=1)[:, None]
        normal = np.column_stack([-unit[:, 1], unit[:, 0]])
        normal *= np.sign(np.sum(normal * (piv - piv.mean(axis=0)), axis=1))[:, None]
        uv = unit * (self.forces[k] * self.force_scale)[:, None]
        self.arrows.set_offsets(0.5 * (ends + g[None, :]) + _ARROW_OFFSET * normal)
        self.arrows.set_UVC(uv[:, 0], uv[:, 1])

    def _corner_labels(self) -> tuple[tuple[str, str], ...]:
        """(label, unit) of each line of the corner readout (the values change per frame)."""
        rtf = self.run.info.get("real_time_factor")
        run = f"run {rtf:.1f}x real time" if isinstance(rtf, (int, float)) else "run real time n/a"
        rows = (("t", "s"), ("deviation", "mm"), ("stroke used l1", "%"),
                ("stroke used l2", "%"))
        if self.forces is not None:
            rows += (("F1", "N"), ("F2", "N"))
        return rows + ((run, ""),)

    def _corner(self, k: int, row: int) -> str:
        """The values of the corner readout at frame k (one per line of :meth:`_corner_labels`)."""
        values = [f"{self.t[row]:.3f}", f"{self.dev[k] / MM:.2f}", f"{100 * self.geo.stroke[k, 0]:.0f}",
                  f"{100 * self.geo.stroke[k, 1]:.0f}"]
        if self.forces is not None:
            values += [f"{self.forces[k, 0]:.2f}", f"{self.forces[k, 1]:.2f}"]
        return "\n".join(values + [""])

    def render(self, k: int) -> np.ndarray:
        """Frame k as an (h, w, 4) uint8 RGBA array (a copy)."""
        self.update(k)
        self.canvas.restore_region(self.background)
        for a in self.artists:
            a.axes.draw_artist(a)
        self.canvas.blit(self.fig.bbox)
        return np.array(self.canvas.buffer_rgba())


def _readout(ax, at: tuple[float, float], va: str, rows, kw: dict):
    """A block of lines 'label  value unit' at ``at`` (axes fraction): labels and units are
    static text in the background, only the returned value text (right-aligned) is redrawn
    per frame, which keeps the glyphs rendered per frame few."""
    size, (x, y) = _SMALL, at
    ax.text(x, y, "\n".join(r[0] for r in rows), transform=ax.transAxes, fontsize=size, va=va)
    renderer = ax.figure.canvas.get_renderer()
    to_axes = ax.transAxes.inverted()
    # the values stand right of the longest label that has one (a last line without a unit, the
    # run's real-time factor, may run on under them)
    widest = ax.text(x, y, max((r[0] for r in rows if r[1]), key=len, default=""), transform=ax.transAxes,
                     fontsize=size, va=va)
    right = to_axes.transform(widest.get_window_extent(renderer).get_points())[1, 0]
    widest.remove()
    probe = ax.text(0, 0, "-000.00", fontsize=size, transform=ax.transAxes)
    width = float(np.diff(to_axes.transform(probe.get_window_extent(renderer).get_points())[:, 0])[0])
    probe.remove()
    ax.text(right + width + 0.01, y, "\n".join(r[1] for r in rows), transform=ax.transAxes, fontsize=size, va=va)
    return ax.text(right + width, y, "", transform=ax.transAxes, fontsize=size, va=va, ha="right", **kw)


def zoom_half_width(dev: np.ndarray, err: np.ndarray, t: np.ndarray, t_approach: float) -> float:
    """Half width [mm] of the zoom: the deviation and tracking error the frames show after the
    approach (90th percentile, 30 % margin), whole millimetres from 2 to 20 mm."""
    sel = t >= t_approach
    both = np.maximum(dev, err)[sel if sel.any() else slice(None)] / MM
    return float(min(20.0, max(2.0, math.ceil(1.3 * float(np.quantile(both, 0.9))))))
