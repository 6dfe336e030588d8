"""Seeing the motion: an animation of a run (GIF through Pillow, MP4 through ffmpeg) and an
extended-XYZ trajectory that OVITO and ASE open.

Both use the run's windows: the position (x, y) and the rotation angle at each window's end,
and the window's mean v_x, v_y, omega.  For an animation the window is chosen so that windows
end at regular times, one per frame: `animation_scenario` sets ``window`` to the number of
timesteps in one frame interval (the hybrid integrator closes windows on simulated time, window
x dt, so frames are exactly regular; for Gear they are too, the step being constant).

    >>> from bumpyline import Scenario                               # doctest: +SKIP
    >>> from bumpyline.animate import animate, write_xyz
    >>> animate(Scenario(phi=2.25, sin_theta=0.08, integrator="hybrid"), "ball.gif", slow=2)
    >>> write_xyz(simulate(Scenario()), "run.xyz")

matplotlib (Agg) and Pillow are imported only when an animation is drawn.
"""

from __future__ import annotations

import dataclasses
import math
import shutil
import subprocess
from pathlib import Path

import numpy as np

from .scenario import ParameterError, Scenario, check_real

__all__ = ["animation_scenario", "animate", "animate_run", "write_xyz", "have_ffmpeg",
           "ffmpeg_exe", "DEFAULT_LINE_BALLS", "MAX_FRAMES", "MAX_FPS", "orientations"]

#: Line balls of an animation when the caller does not say (a few seconds of motion).
DEFAULT_LINE_BALLS = 30
#: The most frames an animation draws unless `max_frames` says otherwise (200 s of video at
#: 25 fps; each frame is held in memory, about 0.6 MB, until the file is written).
MAX_FRAMES = 5000
#: The highest frame rate accepted, frames per second (a GIF stores 1/100 s steps at best).
MAX_FPS = 1000.0


def ffmpeg_exe() -> str | None:
    """The ffmpeg that writes MP4s: ``ffmpeg`` on PATH, else the binary of the imageio-ffmpeg
    package (the ``mp4`` extra), else None."""
    exe = shutil.which("ffmpeg")
    if exe is None:
        try:
            import imageio_ffmpeg

            exe = imageio_ffmpeg.get_ffmpeg_exe()
        except (ImportError, RuntimeError):
            return None
    return exe


def have_ffmpeg() -> bool:
    return ffmpeg_exe() is not None


def _check_positive(name, value, owner="animate", hi=None):
    """value in (0, hi] (hi None: unbounded), by Scenario's own validator."""
    return check_real(owner, name, value, 0, hi, lo_open=True)


#: Why a plane run is not animated, and where its trajectory goes instead.
PLANE_REFUSAL = ("The 'geometry' parameter of animate must be 'line' (the animation draws the "
                 "line's side view; a run on the plane is written for OVITO by `bumpyline run "
                 "--geometry plane --trajectory FILE.xyz`). Got 'plane' instead.")


def _check_line(scenario) -> None:
    if getattr(scenario, "geometry", "line") == "plane":
        raise ParameterError(PLANE_REFUSAL)


def animation_scenario(scenario: Scenario, fps: float = 25.0, slow: float = 1.0) -> Scenario:
    """The scenario with ``window`` set so that one window lasts one frame interval.

    A frame shows 1 / (fps x slow) s of simulated time: slow = 1 is real time, slow = 4 plays
    four times slower.  The window is a whole number of timesteps, so the actual interval is
    rounded to a multiple of dt (`animate` reports the resulting slow-down).
    """
    _check_line(scenario)
    fps = _check_positive("fps", fps, hi=MAX_FPS)
    slow = _check_positive("slow", slow)
    frame_dt = 1.0 / (fps * slow)
    if frame_dt < 0.5 * scenario.timestep:
        raise ParameterError(
            f"The frames of animate would be {frame_dt:.3g} s of simulated time apart (1 / (fps "
            f"x slow) with fps = {fps:g}, slow = {slow:g}), less than the timestep dt = "
            f"{scenario.timestep:.4g} s; lower fps or slow.")
    if frame_dt > scenario.max_time:
        raise ParameterError(
            f"The frames of animate would be {frame_dt:.3g} s of simulated time apart (1 / (fps "
            f"x slow) with fps = {fps:g}, slow = {slow:g}), longer than the run's max_time = "
            f"{scenario.max_time:g} s; raise fps or slow.")
    steps = max(1, int(round(frame_dt / scenario.timestep)))
    return dataclasses.replace(scenario, window=steps)


# ---------------------------------------------------------------------- drawing
class _Scene:
    """One matplotlib figure whose artists are moved from frame to frame."""

    def __init__(self, run, width_pitches=8.0, trace_frames=25, size=(6.4, 3.2), dpi=100):
        from matplotlib.collections import LineCollection
        from matplotlib.patches import Circle

        from .plotting import pyplot

        plt = pyplot()
        s = run.scenario
        self.s, self.run = s, run
        self.fig, self.ax = plt.subplots(figsize=size, dpi=dpi)
        ax = self.ax
        w = run.windows
        self.half = 0.5 * width_pitches * s.pitch
        x_lo, x_hi = float(np.min(w["x"])) - 2 * self.half, float(np.max(w["x"])) + 2 * self.half
        for xc in run.line_x[(run.line_x > x_lo) & (run.line_x < x_hi)]:
            ax.add_patch(Circle((xc, 0.0), s.r, fc="0.8", ec="0.35", lw=0.8))
        self.ball = Circle((w["x"][0], w["y"][0]), s.R, fc="#f2c14e", ec="#8a5a00", lw=1.2,
                           zorder=3)
        ax.add_patch(self.ball)
        (self.mark,) = ax.plot([], [], color="#8a5a00", lw=2.0, zorder=4, solid_capstyle="round")
        self.trace = LineCollection([], linewidths=1.4, zorder=2)
        ax.add_collection(self.trace)
        self.trace_frames = max(2, int(trace_frames))
        self.text = ax.text(0.01, 0.97, "", transform=ax.transAxes, va="top", fontsize=9,
                            family="monospace")
        ax.set_aspect("equal")
        y_top = max(float(np.max(w["y"])) if len(w) else 0.0, s.R + s.r) + s.R * 1.6
        ax.set_ylim(-1.2 * s.r, y_top)
        ax.set_yticks([])
        ax.set_xlabel("x along the line (m)")
        ax.set_title(rf"$\Phi$ = {s.phi:g}, sin$\theta$ = {s.sin_theta:g} "
                     rf"($\theta$ = {s.theta_deg:.2f}°, line frame), $e_n$ = {s.e_n:g}",
                     fontsize=9)
        self.fig.tight_layout()

    def draw(self, i: int, slow: float):
        import matplotlib.colors as mcolors

        w = self.run.windows
        s = self.s
        x, y, ang = float(w["x"][i]), float(w["y"][i]), float(w["angle"][i])
        self.ball.center = (x, y)
        # the mark points up at angle 0 and turns with the ball (omega about z)
        a = ang + math.pi / 2
        self.mark.set_data([x, x + 0.9 * s.R * math.cos(a)], [y, y + 0.9 * s.R * math.sin(a)])
        j0 = max(0, i - self.trace_frames)
        pts = np.column_stack([w["x"][j0:i + 1], w["y"][j0:i + 1]])
        if len(pts) >= 2:
            segs = np.stack([pts[:-1], pts[1:]], axis=1)
            alpha = np.linspace(0.05, 1.0, len(segs))
            rgba = np.tile(mcolors.to_rgba("C3"), (len(segs), 1))
            rgba[:, 3] = alpha
            self.trace.set_segments(segs)
            self.trace.set_color(rgba)
        else:
            self.trace.set_segments([])
        self.ax.set_xlim(x - self.half, x + self.half)
        speed = "real time" if abs(slow - 1) < 0.01 else f"{slow:.3g}x slower"
        self.text.set_text(f"t = {w['t'][i]:6.3f} s   v_x = {w['vx'][i]:+.3f} m/s   ({speed})")
        self.fig.canvas.draw()
        buf = np.asarray(self.fig.canvas.buffer_rgba())
        return buf[:, :, :3].copy()

    def close(self):
        from .plotting import pyplot

        pyplot().close(self.fig)


def animate_run(run, path, *, fps: float = 25.0, slow: float | None = None, mp4: bool = False,
                trace_seconds: float = 1.0, max_frames: int | None = None) -> dict:
    """Draw a run (made with `animation_scenario`, one window per frame) to a GIF and/or MP4.

    Parameters
    ----------
    run : Run
    path : str or path
        ``.gif`` (Pillow) or ``.mp4`` (ffmpeg).
    fps : float
        Frames per second of the file.
    slow : float or None
        The slow-down shown on the frames; None: computed from the window length.
    mp4 : bool
        Also write an MP4 beside a GIF (same name, .mp4), with ffmpeg.
    trace_seconds : float
        Length of the fading trace, in seconds of the video.
    max_frames : int or None
        Stop after this many frames.

    Returns
    -------
    dict: files written, frames, fps, slow (the actual slow-down), simulated time shown (s).
    """
    _check_line(run.scenario)
    path = Path(path)
    ext = path.suffix.lower()
    if ext not in (".gif", ".mp4"):
        raise ParameterError(f"The output of animate must end in .gif or .mp4. Got {str(path)!r}.")
    want_mp4 = ext == ".mp4" or mp4
    if want_mp4 and not have_ffmpeg():
        raise ParameterError("MP4 needs ffmpeg, which is neither on PATH nor installed by "
                             "imageio-ffmpeg (pip install 'bumpyline[mp4]'); write a .gif "
                             "instead (Pillow).")
    w = run.windows
    if len(w) < 2:
        raise ParameterError("The run has fewer than two windows: nothing to animate.")
    if run.window_merges:
        raise ParameterError(
            f"The run has more frames than the engine keeps windows ({len(w)} after "
            f"{run.window_merges} merges in pairs), so its frames are not regular; animate a "
            f"shorter run (line_balls, max_time) or use fewer frames per second.")
    if max_frames is None and len(w) > MAX_FRAMES:
        raise ParameterError(
            f"The animation would have {len(w)} frames, more than {MAX_FRAMES} "
            f"(MAX_FRAMES; {MAX_FRAMES / fps:.0f} s of video at {fps:g} fps); give max_frames "
            f"(--max-frames), a shorter run (--line-balls, --max-time) or a lower fps or slow.")
    frame_dt = float(np.median(w["duration"]))
    actual_slow = 1.0 / (fps * frame_dt)
    shown = slow if slow is not None else actual_slow
    n = len(w) if max_frames is None else min(len(w), int(max_frames))
    # a trace longer than the animation is the whole path (and trace * fps may overflow)
    scene = _Scene(run, trace_frames=int(round(min(trace_seconds * fps, float(n)))))
    files = []
    try:
        frames = [scene.draw(i, shown) for i in range(n)]
    finally:
        scene.close()
    if ext == ".gif":
        from PIL import Image

        imgs = [Image.fromarray(f).convert("P", palette=Image.Palette.ADAPTIVE, colors=64)
                for f in frames]
        path.parent.mkdir(parents=True, exist_ok=True)
        imgs[0].save(path, save_all=True, append_images=imgs[1:],
                     duration=int(round(1000.0 / fps)), loop=0, optimize=False)
        files.append(path)
    if want_mp4:
        mp4_path = path if ext == ".mp4" else path.with_suffix(".mp4")
        _write_mp4(frames, mp4_path, fps)
        files.append(mp4_path)
    return {"files": [str(f) for f in files], "frames": n, "fps": fps, "slow": actual_slow,
            "simulated_time": float(w["t"][n - 1] - (w["t"][0] - w["duration"][0]))}


def _write_mp4(frames, path, fps):
    h, w_, _ = frames[0].shape
    # yuv420p needs even dimensions
    h2, w2 = h - h % 2, w_ - w_ % 2
    cmd = [ffmpeg_exe(), "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24",
           "-s", f"{w2}x{h2}", "-r", f"{fps:g}", "-i", "-", "-pix_fmt", "yuv420p",
           "-vcodec", "libx264", str(path)]
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE)
    try:
        for f in frames:
            proc.stdin.write(np.ascontiguousarray(f[:h2, :w2]).tobytes())
    finally:
        proc.stdin.close()
        rc = proc.wait()
    if rc != 0:
        raise OSError(f"ffmpeg failed (exit status {rc}) writing {path}")


def animate(scenario: Scenario, path, *, fps: float = 25.0, slow: float = 1.0,
            mp4: bool = False, trace_seconds: float = 1.0, max_frames: int | None = None,
            progress: bool | None = None) -> dict:
    """Simulate `scenario` with one window per frame and animate it (see `animate_run`)."""
    from .engine import simulate

    sc = animation_scenario(scenario, fps=fps, slow=slow)
    if max_frames is not None:  # simulate only what is shown (one more window: the last)
        frame_dt = sc.window * sc.timestep
        sc = dataclasses.replace(sc, max_time=min(sc.max_time, (int(max_frames) + 1.5) * frame_dt))
    run = simulate(sc, progress=progress)
    info = animate_run(run, path, fps=fps, mp4=mp4, trace_seconds=trace_seconds,
                       max_frames=max_frames)
    info["run"] = run
    return info


# ---------------------------------------------------------------------- extended XYZ
def write_xyz(run, path, every: int = 1, max_frames: int | None = None) -> int:
    """Write the run's windows as an extended-XYZ trajectory (one frame per window).

    Each frame holds the line balls the ball passes over (the same set in every frame, so
    readers that need a constant atom count are happy) and the moving ball.  Columns
    (``Properties=`` of the comment line): type (``L`` line ball, ``B`` the ball), pos (m,
    z = 0), radius (m), orientation (quaternion x y z w: the rotation by the ball's angle
    about z; identity for line balls), velo (m/s, the window's mean velocity; 0 for line
    balls), omega (rad/s, the angular velocity about z).  OVITO maps these onto its Particle
    Type, Position, Radius, Orientation, Velocity and Angular Velocity.  The particle names
    are not chemical elements, so the column is ``type``, not ``species``: ASE then reads the
    particles as dummy atoms (``X``) with ``type`` and the other columns as arrays.  The
    comment line also carries Time (s, the window's end), pbc="F F F" and the scenario's phi,
    sin_theta, e_n, epsilon.  No Lattice is written: the system is not periodic (OVITO then
    uses the bounding box).

    Parameters
    ----------
    run : Run
    path : str or path
    every : int
        Write every `every`-th window.
    max_frames : int or None
        At most this many frames.

    Returns
    -------
    int : the number of frames written.
    """
    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
        raise ParameterError(f"The 'every' parameter of write_xyz must be an int in the range "
                             f"[1, inf). Got {every!r} instead.")
    if run.scenario.geometry == "plane":
        return _write_plane_xyz(run, path, every, max_frames)
    s = run.scenario
    w = run.windows[::every]
    if max_frames is not None:
        w = w[:max_frames]
    if len(w) == 0:
        raise ParameterError("The run has no windows: nothing to write.")
    lo = float(np.min(w["x"])) - 2 * s.R
    hi = float(np.max(w["x"])) + 2 * s.R
    lx = run.line_x[(run.line_x >= lo) & (run.line_x <= hi)]
    n_atoms = len(lx) + 1
    props = "type:S:1:pos:R:3:radius:R:1:orientation:R:4:velo:R:3:omega:R:3"
    eps = f"epsilon_max={s.epsilon_max:g}" if s.disordered else f"epsilon={s.epsilon:g}"
    fixed = "".join(f"L {x:.9e} 0 0 {s.r:.6e} 0 0 0 1 0 0 0 0 0 0\n" for x in lx)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", encoding="ascii") as fh:
        for row in w:
            half = 0.5 * float(row["angle"])
            fh.write(f"{n_atoms}\n")
            fh.write(f'Properties={props} Time={float(row["t"]):.9g} pbc="F F F" '
                     f"phi={s.phi:g} sin_theta={s.sin_theta:g} e_n={s.e_n:g} {eps} "
                     f'units="SI"\n')
            fh.write(fixed)
            fh.write(f"B {row['x']:.9e} {row['y']:.9e} 0 {s.R:.6e} 0 0 {math.sin(half):.9f} "
                     f"{math.cos(half):.9f} {row['vx']:.9e} {row['vy']:.9e} 0 0 0 "
                     f"{row['omega']:.9e}\n")
    return len(w)


def orientations(windows: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w) of the ball at each window's end on the plane, from the
    identity at the launch: each window turns it by its rotation Delta phi = mean omega times
    duration, applied in order (exact for a constant omega within a window, so first order in
    the window's length; docs/plane.md, "What a run records")."""
    dphi = np.column_stack([windows[f"omega_{c}"] * windows["duration"] for c in "xyz"])
    q = np.array([0.0, 0.0, 0.0, 1.0])
    out = np.empty((len(windows), 4))
    for i, d in enumerate(dphi):
        angle = float(np.linalg.norm(d))
        if angle > 0.0:
            ax = d / angle
            h = 0.5 * angle
            r = np.array([*(ax * math.sin(h)), math.cos(h)])
            # r * q (Hamilton product, scalar last): the window's rotation after the others
            x1, y1, z1, w1 = r
            x2, y2, z2, w2 = q
            q = np.array([w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                          w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                          w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
                          w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2])
            q /= np.linalg.norm(q)
        out[i] = q
    return out


def _write_plane_xyz(run, path, every: int, max_frames) -> int:
    """`write_xyz` on the plane: the ball (type ``B``) and the plane's spheres within reach
    R + r of its path (type ``P``, the same set in every frame), pos (x, y, z; m, the spheres
    at z = 0), radius, orientation (from `orientations`), velo and omega (3 components)."""
    from .plane import build_tile

    s = run.scenario
    all_w = run.windows
    q_all = orientations(all_w)
    sel = np.arange(len(all_w))[::every]
    if max_frames is not None:
        sel = sel[:max_frames]
    if len(sel) == 0:
        raise ParameterError("The run has no windows: nothing to write.")
    w, q = all_w[sel], q_all[sel]
    # the path between window ends, sampled finely enough not to miss a sphere it passes
    xs = np.concatenate(([0.0], all_w["x"]))       # from the launch
    ys = np.concatenate(([s.launch_y0], all_w["y"]))
    seg = np.hypot(np.diff(xs), np.diff(ys))
    n_sub = np.maximum(1, np.ceil(seg / (0.25 * s.r)).astype(int))
    px = np.concatenate([np.linspace(a, b, k, endpoint=False)
                         for a, b, k in zip(xs[:-1], xs[1:], n_sub)] + [xs[-1:]])
    py = np.concatenate([np.linspace(a, b, k, endpoint=False)
                         for a, b, k in zip(ys[:-1], ys[1:], n_sub)] + [ys[-1:]])
    spheres = build_tile(s).spheres_along(px, py, s.R + s.r)
    n_atoms = len(spheres) + 1
    props = "type:S:1:pos:R:3:radius:R:1:orientation:R:4:velo:R:3:omega:R:3"
    kind = s.plane_kind
    desc = (f"coverage={s.coverage:g} seed={s.seed}" if kind == "disordered"
            else f"alpha_deg={s.alpha_deg or 0.0:g}")
    fixed = "".join(f"P {x:.9e} {y:.9e} 0 {s.r:.6e} 0 0 0 1 0 0 0 0 0 0\n" for x, y in spheres)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", encoding="ascii") as fh:
        for row, qq in zip(w, q):
            fh.write(f"{n_atoms}\n")
            fh.write(f'Properties={props} Time={float(row["t"]):.9g} pbc="F F F" '
                     f"geometry=plane plane={kind} phi={s.phi:g} sin_theta={s.sin_theta:g} "
                     f'e_n={s.e_n:g} epsilon={s.epsilon:g} {desc} units="SI"\n')
            fh.write(fixed)
            fh.write(f"B {row['x']:.9e} {row['y']:.9e} {row['z']:.9e} {s.R:.6e} "
                     f"{qq[0]:.9f} {qq[1]:.9f} {qq[2]:.9f} {qq[3]:.9f} "
                     f"{row['vx']:.9e} {row['vy']:.9e} {row['vz']:.9e} "
                     f"{row['omega_x']:.9e} {row['omega_y']:.9e} {row['omega_z']:.9e}\n")
    return len(w)
