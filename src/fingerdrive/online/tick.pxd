# What tick.py uses of the other stages (compiled; interpreted, tick.py imports the same names).
from fingerdrive.online.curve cimport advance, bz_d1, bz_d2, bz_eval, nearest_ahead, partial_length
from fingerdrive.online.layout cimport *
from fingerdrive.online.libm cimport (
    INFINITY,
    M_PI,
    atan2,
    clamp,
    cos,
    fabs,
    fmod,
    isfinite,
    len2d,
    max2,
    min2,
    sin,
    sqrt,
    wrap_pi,
)
from fingerdrive.online.orca cimport ORCA_RESOLVE_S, ORCA_STILL_HORIZON_S, Lines, add_robot, share_of, solve
from fingerdrive.online.plant cimport Plant, dynamic_step, kinematic_step, pd
from fingerdrive.online.reference cimport centrifugal, eq8, held_by_robot
from fingerdrive.online.scene cimport Grid, Neighbours, Statics, World
from fingerdrive.online.schemas cimport Avoid, Meeting, back_off, dodge_at_rest, meet_all, overtaken, would_dodge, comes_by
from fingerdrive.online.schemas cimport avoid_statics, static_surfaces
from fingerdrive.online.shield cimport EscapeBudget, ShieldScratch, shield_forget, shield_stage
