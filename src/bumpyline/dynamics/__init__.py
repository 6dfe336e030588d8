"""The ball-to-ball return map: periodic orbits, their Floquet multipliers, the largest
Lyapunov exponent and the bifurcation diagram; the braking of a fast ball and the bouncing
regime; the basins of coexisting states and the stop and start of a ball (the paper's open
questions, sec. V).

The *section* is the state of the ball each time its centre passes above the top of a line
ball, downhill: s = (v_x, v_y, omega, height), with height = y - (R + r) (negative: the ball
presses into the line ball).  On a regular line every line ball is alike and the tangential
force (paper, eq. (5)) keeps no memory, so s fixes the motion to the next line ball: the
*section map* P(s) is one run of one pitch started from s (`Scenario` with ``start="top"``,
``vx0, vy0, omega0, lift0`` = s).  A periodic motion of period p line balls is a fixed point
of P^p; its Floquet multipliers are the eigenvalues of the Jacobian of P^p there.

By default the map is evaluated by the engine's kernel itself; `ExactMap` (``_exact``) is
a second, event-located integration of the same equations with the map's Jacobian by the
tangent dynamics, for orbits, multipliers and Lyapunov exponents that must not depend on a
finite-difference step or a separation (``method="exact"``).  A run started
from s starts its Gear predictor with the free-flight accelerations, so the map differs from
a long continuous run by the integrator's error, far below the scales of the map
(docs/dynamics.md, "What the map is").  All long work (the bifurcation diagram) goes through
`bumpyline.sweep.run_scenarios`, so it is parallel, resumable and cached in a store.

Units are SI.  Bad input, a point where no periodic orbit exists (regime A or C) or a Newton
iteration that does not converge raise `OrbitError` (a `ParameterError`): one line, never a
silent wrong number.

One private module per study; every public name is imported here, so that
``from bumpyline.dynamics import find_orbit`` is the way to reach it:

- ``_section``: the section state and the map (`section_scenario`, `section_map`,
  `state_scale`, `detect_period`, the period test `period_tolerance` and `repeat_spread`,
  `OrbitError`);
- ``_orbits``: periodic orbits and their multipliers (`find_orbit`, `PeriodicOrbit`,
  `map_noise`, `fd_multiplier_scan`, `convergence_rate`);
- ``_exact``: the exact, event-located map and its tangent Jacobian (`ExactMap`,
  `ExactPassage`, `scaled_map`, `saltation_matrix`);
- ``_lyapunov``: the Lyapunov exponents by the exact map's tangent dynamics
  (`tangent_lyapunov`, `TangentLyapunov`), `lyapunov_exponent`, `ball_lyapunov`, the scan over separations and run
  length `lyapunov_scan`, `ball_lyapunov_scan`;
- ``_bifurcation``: the bifurcation diagram (`bifurcation`);
- ``_theta_bc``: theta_BC from the orbit's stability (`predict_theta_bc`);
- ``_braking``: the braking of a fast ball (`braking`, `last_entry`,
  `survival`, `braking_mechanism`, `fit_braking_law`);
- ``_bouncing``: the bouncing regime (`bouncing`, `saturation`);
- ``_impacts``: the bouncing regime with instantaneous collisions (`ImpactMap`,
  `event_bouncing`, `steady_state`, `fit_speed_laws`, `impact_lyapunov`, `qr_exponents`);
- ``_basins``: the basins of coexisting states (`basins`, `classify_launch`);
- ``_hysteresis``: stop and start (`start_angle`, `rest_scenario`, `hysteresis`,
  `plot_hysteresis_band`);
- ``_store``: the store of a study's runs, shared by the studies above.
"""

from __future__ import annotations

from ._basins import BASIN_STATES, MAX_BASIN_LINE_BALLS, MAX_BASIN_RUNS, Basins, basins, classify_launch
from ._bifurcation import (
                     MAX_BIFURCATION_PASSAGES,
                     MAX_BIFURCATION_RUNS,
                     PERIODIC_TOL,
                     Bifurcation,
                     bifurcation,
)
from ._bouncing import (
                     BOUNCE_CHECKS,
                     BOUNCE_PROFILE_POINTS,
                     BOUNCE_RUNAWAY_FLIGHT,
                     Bouncing,
                     bouncing,
                     saturation,
)
from ._braking import (
                     BRAKING_AVERAGE,
                     BRAKING_SIGMAS,
                     BRAKING_STAY,
                     GAMMA_BINS,
                     Braking,
                     braking,
                     braking_mechanism,
                     fit_braking_law,
                     forward_mean,
                     last_entry,
                     survival,
)
from ._exact import (
                     COMPLEX_STEP,
                     EXACT_FD_STEPS,
                     EXACT_RTOL,
                     GRAZING_REL,
                     MAX_EVENTS,
                     ExactMap,
                     ExactPassage,
                     saltation_matrix,
                     scaled_map,
)
from ._hysteresis import (
                     REST_SPEED,
                     REST_TIME,
                     Hysteresis,
                     hysteresis,
                     plot_hysteresis_band,
                     rest_scenario,
                     start_angle,
)
from ._impacts import (
                     IMPACT_FD_STEP,
                     IMPACT_PROFILE_BINS,
                     IMPACT_RUNAWAY_FLIGHT,
                     EventBouncing,
                     ImpactMap,
                     event_bouncing,
                     fit_speed_laws,
                     impact_lyapunov,
                     launch_state,
                     map_run,
                     qr_exponents,
                     steady_state,
)
from ._lyapunov import (
                     LYAPUNOV_ABS,
                     LYAPUNOV_D0S,
                     LYAPUNOV_MIN_AGREEING,
                     LyapunovResult,
                     LyapunovScan,
                     TangentLyapunov,
                     ball_lyapunov,
                     ball_lyapunov_scan,
                     lyapunov_exponent,
                     lyapunov_scan,
                     tangent_lyapunov,
)
from ._orbits import (
                     FD_AGREE,
                     FD_MIN_AGREEING,
                     FD_STEPS,
                     NOISE_EPS,
                     NOISE_FACTOR,
                     NOISE_SAMPLES,
                     PeriodicOrbit,
                     convergence_rate,
                     fd_multiplier_scan,
                     find_orbit,
                     map_noise,
)
from ._section import (
                     HEIGHT_SCALE,
                     MAP_MAX_TIME,
                     PERIODIC_HEIGHT,
                     PERIODIC_REL,
                     STATE_NAMES,
                     OrbitError,
                     detect_period,
                     period_tolerance,
                     repeat_spread,
                     section_map,
                     section_scenario,
                     state_scale,
)
from ._theta_bc import ThetaBC, predict_theta_bc

__all__ = ["OrbitError", "STATE_NAMES", "section_scenario", "section_map", "state_scale",
           "PeriodicOrbit", "find_orbit", "detect_period", "convergence_rate", "lyapunov_exponent",
           "LyapunovResult", "ball_lyapunov", "Bifurcation", "bifurcation", "predict_theta_bc",
           "ThetaBC", "Braking", "braking", "braking_mechanism", "fit_braking_law", "GAMMA_BINS",
           "BRAKING_STAY", "BRAKING_AVERAGE", "BRAKING_SIGMAS", "forward_mean", "last_entry",
           "survival",
           "Bouncing", "bouncing", "saturation", "BOUNCE_CHECKS", "BOUNCE_RUNAWAY_FLIGHT",
           "BASIN_STATES", "classify_launch", "Basins", "basins", "start_angle", "rest_scenario",
           "Hysteresis", "hysteresis", "plot_hysteresis_band", "MAP_MAX_TIME", "HEIGHT_SCALE",
           "PERIODIC_TOL", "MAX_BIFURCATION_RUNS", "MAX_BIFURCATION_PASSAGES",
           "BOUNCE_PROFILE_POINTS", "MAX_BASIN_RUNS", "MAX_BASIN_LINE_BALLS", "REST_SPEED",
           "REST_TIME", "FD_AGREE", "FD_MIN_AGREEING", "FD_STEPS", "NOISE_EPS", "NOISE_FACTOR", "NOISE_SAMPLES",
           "fd_multiplier_scan", "map_noise", "PERIODIC_HEIGHT", "PERIODIC_REL",
           "period_tolerance", "repeat_spread", "LYAPUNOV_ABS", "LYAPUNOV_D0S",
           "LYAPUNOV_MIN_AGREEING", "LyapunovScan", "ball_lyapunov_scan", "lyapunov_scan",
           "ExactMap", "ExactPassage", "EXACT_RTOL", "EXACT_FD_STEPS", "GRAZING_REL",
           "scaled_map", "TangentLyapunov", "tangent_lyapunov", "saltation_matrix",
           "MAX_EVENTS", "COMPLEX_STEP",
           "ImpactMap", "EventBouncing", "event_bouncing", "steady_state", "fit_speed_laws",
           "impact_lyapunov", "qr_exponents", "IMPACT_FD_STEP", "map_run",
           "launch_state", "IMPACT_PROFILE_BINS", "IMPACT_RUNAWAY_FLIGHT"]
