"""3D study: an animation (GIF) of a sphere on the triangular plane, drawn in 3D.

Parameters: the triangular lattice at alpha = 0, Phi = 2.25, sin theta = 0.07, e_n = 0.7,
mu = 0.13, the default launch (y0 = 0.5 mm, v_x = 0.3 m/s); 25 spacings (12 in quick mode),
one frame per window, played three times slower than real time.  The plane's spheres near the
path are drawn in grey, the ball in gold with a line that turns with it (its orientation
integrated from the windows' angular velocities, `bumpyline.animate.orientations`), and its
path as a red trace.  The same run as extended XYZ (`bumpyline run --geometry plane
--trajectory`) opens in OVITO.  No claim is checked here.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from . import _common as common
from . import _plane as pl

KEY = "3d-animation"
OUTPUTS = ("plane_animation",)
TITLE = "3D: animation of a sphere on the triangular plane"
CAPTION = "Triangular lattice, Phi = 2.25, sin theta = 0.07; three times slower than real time."
PAPER = "(an illustration: no claim)"
CLAIMS = ()

FPS = 20.0
SLOW = 3.0


def scenario(quick: bool, runner=None):
    base = pl.plane_scenario(runner, "triangular", phi=2.25, sin_theta=0.07,
                             line_balls=12 if quick else 25)
    steps = max(1, int(round(1.0 / (FPS * SLOW) / base.timestep)))
    return dataclasses.replace(base, window=steps)


def plan(quick: bool = False, runner=None):
    with common.borrowed(runner) as rr:
        return [(scenario(quick, rr), True)]


def data(quick: bool = False, runner=None) -> dict:
    from ..animate import orientations

    with common.borrowed(runner) as rr:
        s = scenario(quick, rr)
        rec = rr.record(s)
    w = rec.windows
    return {"figure": "plane_animation", "quick": quick, "scenario": s.to_dict(),
            "t": w["t"], "x": w["x"], "y": w["y"], "z": w["z"], "vx": w["vx"],
            "q": orientations(w), "frames": len(w)}


def _sphere(ax, c, radius, color, n=10, alpha=1.0):
    u = np.linspace(0, 2 * np.pi, n + 1)
    v = np.linspace(0, np.pi, n // 2 + 1)
    x = c[0] + radius * np.outer(np.cos(u), np.sin(v))
    y = c[1] + radius * np.outer(np.sin(u), np.sin(v))
    z = c[2] + radius * np.outer(np.ones_like(u), np.cos(v))
    return ax.plot_surface(x, y, z, color=color, linewidth=0, shade=True, alpha=alpha)


def _rotate(q, v):
    """v turned by the unit quaternion q = (x, y, z, w)."""
    u, w = np.asarray(q[:3]), float(q[3])
    return v + 2.0 * w * np.cross(u, v) + 2.0 * np.cross(u, np.cross(u, v))


class _Scene:
    def __init__(self, data):
        from mpl_toolkits.mplot3d import Axes3D  # noqa: F401 - registers the projection

        from ..plane import build_tile
        from ..scenario import Scenario

        plt = common.pyplot()
        self.d = data
        self.s = s = Scenario.from_dict(data["scenario"])
        self.fig = plt.figure(figsize=(6.4, 4.4), dpi=90)
        self.ax = self.fig.add_subplot(projection="3d")
        x, y = data["x"], data["y"]
        self.half = 3.0 * s.pitch
        lo = np.array([x.min() - 2 * self.half, y.min() - self.half - s.R])
        hi = np.array([x.max() + 2 * self.half, y.max() + self.half + s.R])
        c = build_tile(s).spheres_near(*(0.5 * (lo + hi)), 0.5 * float(np.hypot(*(hi - lo))))
        self.spheres = c[np.all((c > lo) & (c < hi), axis=1)]

    def draw(self, i):
        ax, s, d = self.ax, self.s, self.d
        cx, cy, cz = float(d["x"][i]), float(d["y"][i]), float(d["z"][i])
        ax.cla()
        near = self.spheres[(np.abs(self.spheres[:, 0] - cx) < self.half + s.r)
                            & (np.abs(self.spheres[:, 1] - cy) < self.half + s.r)]
        for c in near:
            _sphere(ax, (c[0], c[1], 0.0), s.r, "0.72", n=8)
        _sphere(ax, (cx, cy, cz), s.R, "#f2c14e", n=14)
        tip = _rotate(d["q"][i], np.array([0.0, 0.0, 1.7 * s.R]))
        ax.plot([cx, cx + tip[0]], [cy, cy + tip[1]], [cz, cz + tip[2]], color="#8a5a00", lw=2)
        j0 = max(0, i - 40)
        ax.plot(d["x"][j0:i + 1], d["y"][j0:i + 1], d["z"][j0:i + 1], color="C3", lw=1.2)
        ax.set_xlim(cx - self.half, cx + self.half)
        ax.set_ylim(cy - self.half, cy + self.half)
        ax.set_zlim(-s.r, 2 * self.half - s.r)
        ax.set_box_aspect((1, 1, 1))
        ax.set_axis_off()
        ax.view_init(elev=28, azim=-62)
        ax.set_title(rf"$\Phi$ = {s.phi:g}, sin$\theta$ = {s.sin_theta:g}, triangular plane: "
                     f"t = {d['t'][i]:.3f} s, v_x = {d['vx'][i]:+.3f} m/s ({SLOW:g}x slower)",
                     fontsize=8)
        self.fig.canvas.draw()
        return np.asarray(self.fig.canvas.buffer_rgba())[:, :, :3].copy()

    def close(self):
        common.pyplot().close(self.fig)


def plot(data: dict, ax=None):
    """The last frame, as a still (`make` writes the GIF)."""
    plt = common.pyplot()
    scene = _Scene(data)
    try:
        img = scene.draw(data["frames"] - 1)
    finally:
        scene.close()
    fig = None
    if ax is None:
        fig, ax = plt.subplots(figsize=(6.4, 4.4))
    ax.imshow(img)
    ax.set_axis_off()
    return common.finish(fig, ax)


def _draw(plot, data, outdir, stem: str):
    """Write STEM.gif (Pillow) and a still of its last frame, STEM.png."""
    from pathlib import Path

    from PIL import Image

    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    scene = _Scene(data)
    frames = []
    try:
        for i in range(data["frames"]):
            frames.append(Image.fromarray(scene.draw(i)))
    finally:
        scene.close()
    gif = outdir / f"{stem}.gif"
    frames[0].save(gif, save_all=True, append_images=frames[1:], duration=int(1000 / FPS),
                   loop=0, optimize=False)
    png = outdir / f"{stem}.png"
    frames[-1].save(png)
    return [png, gif]


make = common.maker(data, plot, _draw, "plane_animation")
"""Write plane_animation.gif (Pillow) and a still of its last frame, plane_animation.png."""


def measured(data: dict) -> list[str]:
    return [f"{data['frames']} frames over {float(data['t'][-1]):.2f} s of motion "
            f"(x from 0 to {float(data['x'][-1]):.3f} m, y ends at "
            f"{1e3 * float(data['y'][-1]):.2f} mm)."]
