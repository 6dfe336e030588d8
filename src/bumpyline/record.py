"""A run's record as data: the tables' dtypes and `Record`, what one run recorded and what the
store keeps (docs/model.md, "What a run records").

A record depends only on the `Scenario` (and the model version); every observable is computed
from it by `bumpyline.analysis.measure`, which re-exports the names defined here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._json import jsonable
from .scenario import Scenario

__all__ = ["IMPACT_DTYPE", "WINDOW_DTYPE", "SECTION_DTYPE", "PLANE_IMPACT_DTYPE",
           "PLANE_WINDOW_DTYPE", "Record", "is_plane"]


IMPACT_DTYPE = np.dtype([
    ("t", "f8"), ("line_ball", "i8"), ("gamma", "f8"), ("v_n", "f8"), ("v_t", "f8"),
    ("omega", "f8"), ("flight_time", "f8"), ("contact_duration", "f8"),
])
"""One row per impact (the start of a contact with a line ball not touched the step before).

t (s), line_ball (index; 0 is the ball the run starts on), gamma (impact angle, rad, negative
on the uphill side of the line ball), v_n = v.n and v_t = v.s just before impact (m/s; n points
from the line-ball centre to the ball's, s = (n_y, -n_x); v_n < 0 approaching), omega (rad/s),
flight_time (s since the ball last touched no line ball; 0 when another contact was on),
contact_duration (s; NaN for a contact still on when the run ended)."""

WINDOW_DTYPE = np.dtype([
    ("t", "f8"), ("duration", "f8"), ("x", "f8"), ("y", "f8"), ("angle", "f8"),
    ("vx", "f8"), ("vy", "f8"), ("omega", "f8"), ("contact", "f8"), ("vx2", "f8"),
])
"""One row per averaging window: end time t (s), duration (s), position x, y (m; x from the
centre of line ball 0) and rotation angle (rad) at its end, time averages of vx, vy (m/s) and
omega (rad/s), the fraction of the window with a contact, and vx2 (m^2/s^2), the
duration-weighted mean of the squared v_x of the windows the kernel closed that it is made of:
vx**2 for a window that was never merged, and what keeps the spread of the windowed v_x exact
when windows are merged (docs/model.md, "What a run records").  The kernel's windows are
`window` steps long, doubled each time the engine merges its table (`window_merges`), which
only a run of more than 2**16 windows does."""

SECTION_DTYPE = np.dtype([
    ("t", "f8"), ("line_ball", "i8"), ("v_x", "f8"), ("v_y", "f8"), ("omega", "f8"),
    ("height", "f8"), ("contacts", "i8"), ("direction", "i8"),
])
"""One row each time the ball's centre passes above the top of a line ball (x = the line ball's
x), in either direction (`simulate(..., record_section=True)`): t (s), line_ball (index; 0 is
the ball the run starts on), v_x, v_y (m/s) and omega (rad/s) at that instant, height =
y - (R + r) (m: the centre's height above its height touching the top; negative when it presses
into it), contacts (line balls in contact during the step of the crossing; 0 in flight) and
direction (+1 downhill, -1 uphill).  Exact in the hybrid's flights; interpolated on the Gear
polynomial of the step (fifth order) for Gear and the hybrid's contacts, second order for
Verlet (docs: the kernel module's docstring)."""

PLANE_IMPACT_DTYPE = np.dtype([
    ("t", "f8"), ("sphere", "i8"), ("cx", "f8"), ("cy", "f8"), ("gamma", "f8"), ("psi", "f8"),
    ("v_n", "f8"), ("v_t", "f8"), ("omega_x", "f8"), ("omega_y", "f8"), ("omega_z", "f8"),
    ("flight_time", "f8"), ("hop", "f8"), ("contact_duration", "f8"),
])
"""One row per impact on the plane (a contact with a plane sphere not touched the step
before; docs/plane.md, "What a run records").

t (s); sphere (index in the tile) and its centre cx, cy in the unwrapped plane (m); gamma, the
3D impact angle between the line of centres n and the plane's normal (rad, in [0, pi/2));
psi, its azimuth atan2(n_y, n_x) (rad; pi on the sphere's uphill side, 0 downhill); v_n = v.n
(m/s, < 0 approaching) and v_t = |v - v_n n| just before impact; omega_x, omega_y, omega_z
(rad/s); flight_time (s since the ball last touched nothing; 0 if another contact was on);
hop (m: the highest centre height of that flight less R + r, the height on top of a plane
sphere; 0 without a flight); contact_duration (s; NaN for a contact still on at the end)."""

PLANE_WINDOW_DTYPE = np.dtype([
    ("t", "f8"), ("duration", "f8"), ("x", "f8"), ("y", "f8"), ("z", "f8"),
    ("phi_x", "f8"), ("phi_y", "f8"), ("phi_z", "f8"), ("vx", "f8"), ("vy", "f8"), ("vz", "f8"),
    ("omega_x", "f8"), ("omega_y", "f8"), ("omega_z", "f8"), ("contact", "f8"), ("vx2", "f8"),
])
"""One row per averaging window on the plane: end time t and duration (s); the position at
its end (x, y unwrapped: x from plane sphere 0 down the slope, y across it; z the height of
the centre above the plane's centres; m); the rotation vector phi = integral of omega dt at
its end (rad; not an orientation: docs/plane.md); the time averages of v and omega (m/s,
rad/s); the fraction of the window with a contact; vx2 as in `WINDOW_DTYPE`."""


def is_plane(record) -> bool:
    """True for a record (or scenario) of the plane (geometry="plane")."""
    s = getattr(record, "scenario", record)
    return getattr(s, "geometry", "line") == "plane"



@dataclass(frozen=True, eq=False)
class Record:
    """What one run recorded (SI units): data, independent of any analysis.

    Attributes
    ----------
    scenario : Scenario
    termination : str
        Why the run ended: "line_balls", "max_time", "rest", "runaway" or "line_end".
    windows : numpy structured array of WINDOW_DTYPE
    impacts : numpy structured array of IMPACT_DTYPE
    final : dict
        The state at the end: x (m, from the centre of line ball 0), y (m), angle (rad),
        vx, vy (m/s), omega (rad/s).
    energy : dict
        J: initial (kinetic at the launch), kinetic_translational, kinetic_rotational,
        potential (relative to the launch), elastic (in the contact springs) at the end, and
        dissipated_normal, dissipated_tangential over the run.
    steps, flights : int
        MD timesteps (for the hybrid integrator: inside contacts only) and free flights done
        in closed form.
    simulated_time, wall_time : float
        s.
    line_balls_passed : int
        The line ball under the ball's centre at the end (0 is the first).  It can exceed
        `line_balls` by the length of the last flight: the run stops at the first step (or,
        for the hybrid, the first landing) past the stop.
    max_flight : float
        Longest flight, m (horizontal distance between losing and regaining contact).
    window_merges : int
        Times the window table was halved by merging neighbours (docs/model.md).
    contact_time : float
        s with at least one contact.
    impacts_recorded : bool
        False for a run made with ``simulate(..., record_impacts=False)``: `impacts` is then
        empty and the impacts per line ball are not measured (NaN).
    provenance : dict
        Where and by what it was computed: bumpyline, model, numba, numpy and Python
        versions, the CPU and the platform (never part of a store key).
    tables : dict
        Further tables by name (numpy arrays), if the engine records any.
    extra : dict
        Counters of one geometry only, JSON-ready; on the plane: max_hop (m, the highest
        flight's centre above R + r), neighbour_builds (contact-search rebuilds), runaway
        ("hop" or "flight" for a run stopped as a runaway, else None), coverage (of the
        plane made) and, on the disordered plane, packing ("rsa" or "dense") and psi6 (its
        local hexatic order).  Empty on the line.

    On the plane (geometry="plane") windows and impacts are of `PLANE_WINDOW_DTYPE` and
    `PLANE_IMPACT_DTYPE`; `final` holds x, y, z, phi_x, phi_y, phi_z, vx, vy, vz, omega_x,
    omega_y, omega_z; `line_balls_passed` counts the spacings 2 r (1 + epsilon) x has passed;
    `max_flight` is horizontal; `bumpyline.plane.build_tile(record.scenario)` rebuilds the
    plane (docs/plane.md).
    """

    scenario: Scenario
    termination: str
    windows: np.ndarray
    impacts: np.ndarray
    final: dict
    energy: dict
    steps: int
    flights: int
    simulated_time: float
    wall_time: float
    line_balls_passed: int
    max_flight: float
    window_merges: int
    contact_time: float
    impacts_recorded: bool = True
    provenance: dict = field(default_factory=dict)
    tables: dict = field(default_factory=dict)
    _line_x: Any = field(default=None, repr=False)
    extra: dict = field(default_factory=dict)

    #: The scalar fields (everything but the scenario and the tables), as stored.
    SCALARS = ("termination", "final", "energy", "steps", "flights", "simulated_time",
               "wall_time", "line_balls_passed", "max_flight", "window_merges", "contact_time",
               "impacts_recorded")

    @property
    def line_x(self) -> np.ndarray:
        """Line-ball centres, m, relative to line ball 0 (rebuilt from the scenario); None on
        the plane (see `bumpyline.plane.build_tile`)."""
        if is_plane(self):
            return None
        if self._line_x is None:
            from .line import build_line

            x, i0 = build_line(self.scenario)
            object.__setattr__(self, "_line_x", x - x[i0])
        return self._line_x

    @property
    def line_origin(self) -> int:
        """Index of line ball 0 in `line_x`."""
        if is_plane(self):
            return 0
        from .line import BACK_MARGIN

        return BACK_MARGIN + int(math.ceil(self.scenario.phi))

    def balance_error(self) -> float:
        """J: final kinetic + potential + elastic + dissipated - initial (0 if exact)."""
        e = self.energy
        return (e["kinetic_translational"] + e["kinetic_rotational"] + e["potential"]
                + e["elastic"] + e["dissipated_normal"] + e["dissipated_tangential"]
                - e["initial"])

    def scalars(self) -> dict[str, Any]:
        """The record without its scenario and tables, JSON-ready (non-finite as None);
        with `extra` when it has any (the plane's)."""
        out = {k: _json_ready(getattr(self, k)) for k in self.SCALARS}
        if self.extra:
            out["extra"] = jsonable(self.extra)
        return out


def _json_ready(x):
    """`jsonable(x)` (the same values), quicker for what a record's scalars mostly are: a
    float, an int, a bool, a str, or a dict of floats with str keys."""
    t = type(x)
    if t is float:
        return x if math.isfinite(x) else None
    if t is int or t is bool or t is str:
        return x
    if t is dict and all(type(k) is str and type(v) is float for k, v in x.items()):
        return {k: v if math.isfinite(v) else None for k, v in x.items()}
    return jsonable(x)
