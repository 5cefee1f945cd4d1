"""The paper's numbers, in one place (*Robust Hitting with Dynamics Shaping*; docs/design.md §3-4).

Every constant the paper gives (or that docs/design.md fixes where the paper is silent) lives here, in SI
units except where the name says ``_DEG``; modules that use one import it from here, so the report
can render the settings it ran with instead of restating them. Nothing here computes.
"""

from __future__ import annotations

__all__ = [
    "BALL_DIAMETER",
    "BAT_WIDTH",
    "BRAKE_DAMPING",
    "EPS_DEG",
    "FIG3_DURATION",
    "FIG3_Q0_DEG",
    "FIG3_QF_DEG",
    "HIT_VELOCITY",
    "MAX_DISTANCE",
    "NOISE_PERIOD",
    "NOISE_VARIANCE",
    "N_VIA",
    "OTHER_NOISE_PERIOD",
    "PADDLE_THICKNESS",
    "PATH_DAMPING",
    "PATH_GAIN",
    "PRINTED_NOISE_VARIANCE",
    "RESULTS",
    "SECTION2_TIME",
    "SECTION2_TRIALS",
    "SECTION2_VARIANCE",
    "STEP_RATIO",
    "STOP_SPEED",
    "TARGET",
]

# -- section IV: the task --------------------------------------------------------------------------
#: Hitting point p_h [m] and desired hitting velocity [m/s] (section IV).
TARGET = (0.1, 0.45)
HIT_VELOCITY = (2.0, 0.0)

# -- section III / IV-A: the planner ---------------------------------------------------------------
#: Phase 1: the search stops at a deviation below eps [deg]; the step is Delta theta_1 = q / 25.
EPS_DEG = 1e-3
STEP_RATIO = 1.0 / 25.0
#: Phase 2: virtual-force gain k_s [N], damping C_p diagonal [N m s/rad], stop distance [m].
PATH_GAIN = 0.2
PATH_DAMPING = (0.0, 0.0, 0.2)
MAX_DISTANCE = 0.42
#: Phase 3: via configurations, hitting point included.
N_VIA = 9
#: Braking, eq. (7): C_b diagonal [N m s/rad], and the end-point speed that ends it [m/s].
BRAKE_DAMPING = (500.0, 250.0, 300.0)
STOP_SPEED = 1e-3

# -- section II-B: the Fig. 3 motion and its noise -------------------------------------------------
#: The Fig. 3 rest-to-rest quintic: start and goal configurations [deg], duration [s].
FIG3_Q0_DEG = (26.85, 118.0, 16.25)
FIG3_QF_DEG = (64.34, 70.35, -95.07)
FIG3_DURATION = 0.3
#: Torque-noise variance per joint [N^2 m^2], trials, and the intermediate time of Fig. 4 [s].
SECTION2_VARIANCE = (4.0, 4.0, 4.0)
SECTION2_TRIALS = 50
SECTION2_TIME = 0.18

# -- section IV-B/C: noise, bat and ball -----------------------------------------------------------
#: The paper prints "(16, 16)" for a three-joint arm; docs/design.md §4 reads it as sigma^2 = 16 on every
#: joint [N^2 m^2], drawn every Delta_n = 0.1 ms [s] and held.
NOISE_VARIANCE = (16.0, 16.0, 16.0)
NOISE_PERIOD = 1e-4
#: The variance as the paper prints it, "(16, 16)" [N^2 m^2], and the other sample period Delta_n [s]
#: the study reads it with: docs/design.md §4's other readings are (16, 16, 0) at 0.1 ms and 16 on every
#: joint held 1 ms.
PRINTED_NOISE_VARIANCE = (16.0, 16.0)
OTHER_NOISE_PERIOD = 1e-3
#: Planar bat width l_b and ball diameter D_t [m].
BAT_WIDTH = 0.024
BALL_DIAMETER = 0.010
#: A 3-D bat is a square paddle BAT_WIDTH x BAT_WIDTH of this thickness [m] (the paper is planar;
#: docs/design.md §7 fixes it).
PADDLE_THICKNESS = 0.002
#: What the paper reports: hits out of 50 trials, and the ball's direction band [deg].
RESULTS = {"shaped_hits": 50, "baseline_hits": 10, "trials": 50, "direction_band_deg": 10.0}
