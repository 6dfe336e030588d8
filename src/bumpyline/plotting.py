"""Plots of a single Run: the windowed velocities against time and the ball's path over the line.

Functions take a Run and an optional matplotlib Axes and return the Axes, so they compose into
other figures; `plot_run` makes the whole three-panel figure and saves it.  This is the only
core module that imports matplotlib, and only when called.
"""

from __future__ import annotations

import numpy as np

__all__ = ["pyplot", "plot_velocities", "plot_path", "plot_path_from_above", "plot_run"]


def pyplot():
    """matplotlib.pyplot, on the Agg backend unless a non-interactive one is already set (so
    that figures are written without a display); the package's only way to reach pyplot."""
    import matplotlib

    backend = matplotlib.get_backend().lower()
    # a notebook's backend (module://matplotlib_inline..., ipympl) shows figures inline: keep it
    if not backend.startswith("module://") and backend not in ("agg", "pdf", "svg", "cairo",
                                                                 "pgf"):
        try:
            matplotlib.use("Agg")
        except Exception:  # noqa: BLE001 - an interactive backend already in use is fine
            pass
    import matplotlib.pyplot as plt

    return plt


def _axes(ax):
    """`ax`, or new axes (``pyplot().subplots()``) when it is None."""
    if ax is None:
        _, ax = pyplot().subplots()
    return ax


def plot_velocities(run, ax=None):
    """Windowed v_x(t) and omega R(t) (rolling sense: -omega R), with v̄ and the transient."""
    ax = _axes(ax)
    w = run.windows
    R = run.scenario.R
    ax.plot(w["t"], w["vx"], lw=0.8, label=r"$v_x$ (window average)")
    if run.scenario.geometry == "plane":  # rolling downhill is omega_y R = v_x
        ax.plot(w["t"], w["omega_y"] * R, lw=0.8, alpha=0.8, label=r"$\omega_y R$")
        ax.plot(w["t"], w["vy"], lw=0.6, alpha=0.7, label=r"$v_y$ (lateral)")
    else:
        ax.plot(w["t"], -w["omega"] * R, lw=0.8, alpha=0.8, label=r"$-\omega R$")
    t0 = run.steady_start_time
    if 0 < t0 < float("inf"):
        ax.axvline(t0, color="grey", ls=":", lw=1, label="end of transient")
    if run.regime == "B":
        ax.axhline(run.mean_velocity, color="k", ls="--", lw=1,
                   label=rf"$\bar v$ = {run.mean_velocity:.4g} m/s")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("velocity (m/s)")
    ax.legend(fontsize="small", loc="best")
    return ax


def plot_path(run, ax=None, last_line_balls: float = 4.0):
    """The ball's centre over the last few line balls, with the line balls drawn to scale."""
    from matplotlib.patches import Circle

    ax = _axes(ax)
    s = run.scenario
    w = run.windows
    if len(w) == 0:
        return ax
    x_end = w["x"][-1]
    x_lo = x_end - last_line_balls * s.pitch
    sel = w["x"] >= x_lo
    ax.plot(w["x"][sel], w["y"][sel], lw=0.8, color="C3", label="ball centre")
    for xc in run.line_x[(run.line_x > x_lo - s.r) & (run.line_x < x_end + 2 * s.R)]:
        ax.add_patch(Circle((xc, 0.0), s.r, fc="0.85", ec="0.4", lw=0.6))
    ax.add_patch(Circle((x_end, w["y"][-1]), s.R, fc="none", ec="C3", lw=0.8))
    ax.set_aspect("equal")
    ax.set_xlim(x_lo - s.r, x_end + s.R * 1.2)
    ax.set_ylim(-s.r * 1.1, max(np.max(w["y"][sel]) if sel.any() else 0, 0) + s.R * 1.2)
    ax.set_xlabel("x along the line (m)")
    ax.set_ylabel("y (m)")
    ax.legend(fontsize="small", loc="upper left")
    return ax


def plot_path_from_above(run, ax=None, max_spheres: int = 20000):
    """The plane seen from above: the ball's centre (x, y) over the whole run, and the plane's
    spheres under it (drawn to scale when at most `max_spheres` of them are in view)."""
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle

    from .plane import build_tile

    ax = _axes(ax)
    s = run.scenario
    w = run.windows
    if len(w) == 0:
        return ax
    x, y = w["x"], w["y"]
    pad = 2.0 * s.R
    x_lo, x_hi = min(0.0, x.min()) - pad, x.max() + pad
    y_lo, y_hi = min(0.0, y.min()) - pad, max(0.0, y.max()) + pad
    area = (x_hi - x_lo) * (y_hi - y_lo)
    if area / (4 * s.r * s.r) < max_spheres:
        tile = build_tile(s)
        cx, cy = 0.5 * (x_lo + x_hi), 0.5 * (y_lo + y_hi)
        c = tile.spheres_near(cx, cy, 0.5 * np.hypot(x_hi - x_lo, y_hi - y_lo))
        c = c[(c[:, 0] > x_lo) & (c[:, 0] < x_hi) & (c[:, 1] > y_lo) & (c[:, 1] < y_hi)]
        ax.add_collection(PatchCollection([Circle(p, s.r) for p in c], fc="0.88", ec="0.55",
                                          lw=0.3))
    ax.plot(x, y, lw=0.8, color="C3", label="ball centre")
    ax.add_patch(Circle((x[-1], y[-1]), s.R, fc="none", ec="C3", lw=0.8))
    ax.set_aspect("equal")
    ax.set_xlim(x_lo, x_hi)
    ax.set_ylim(y_lo, y_hi)
    ax.set_xlabel("x down the slope (m)")
    ax.set_ylabel("y across the slope (m)")
    ax.legend(fontsize="small", loc="upper left")
    return ax


def plot_run(run, path: str | None = None):
    """The three-panel summary figure of a run; saved to `path` if given.  Returns the Figure."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(8, 7), gridspec_kw={"height_ratios": [1.3, 1]})
    plot_velocities(run, axes[0])
    s = run.scenario
    axes[0].set_title(rf"$\Phi$={s.phi:g}, sin$\theta$={s.sin_theta:g}, $e_n$={s.e_n:g}, "
                      rf"$\mu$={s.mu:g}: regime {run.regime}")
    if s.geometry == "plane":
        plot_path_from_above(run, axes[1])
    else:
        plot_path(run, axes[1])
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=120)
        plt.close(fig)
    return fig
