# The one place the tick's buffers are laid out: the parameter vector, the robot matrix, the tracker's
# state columns, the statuses and the outputs. Compiled modules cimport these enums; interpreted,
# fingerdrive.online.layout reads this file. A comment after a parameter names its TrackerParams,
# SchemaParams, ShieldParams (shield_*: ShieldParams.engine_values) or controller field (the name the
# Python side fills it from).

cdef enum:  # Param
    P_DT  # dt_s
    P_HEADING_TIME  # heading_time_s
    P_CLOSED_FORM  # closed_form
    P_PROPAGATE  # propagate_joints
    P_DS_COMMANDED  # ds_commanded
    P_GOAL_RADIUS  # goal_radius_m
    P_GOAL_DECEL  # goal_decel_m_s2
    P_GOAL_TOLERANCE  # goal_tolerance_m
    P_OBSTACLE_BRAKE  # obstacle_brake_m_s2
    P_CREEP  # creep_speed_m_s
    P_BLOCKED_AFTER  # blocked_after_s
    P_BLOCKED_PROGRESS  # blocked_progress_m
    P_PATH_GAIN  # path_gain
    P_OBSTACLE_GAIN  # obstacle_gain
    P_INFLUENCE  # influence_m
    P_SAFETY_MARGIN  # safety_margin_m
    P_SWIRL  # swirl
    P_WALL_INFLUENCE  # wall_influence_m
    P_MAP_INFLUENCE  # map_influence_m
    P_DODGE_GAIN  # dodge_gain
    P_DODGE_RANGE  # dodge_range_m
    P_HORIZON  # horizon_s
    P_MIN_TIME  # min_time_s
    P_DODGE_MARGIN  # dodge_margin_m
    P_REPEL_ZONE  # repel_zone
    P_KP  # kp_n_m_rad
    P_KD  # kd_n_m_s_rad
    P_MAX_LAG  # max_lag_rad
    P_PD_VELOCITY  # pd_velocity
    P_SUBSTEPS  # substeps
    P_FRICTION  # wheel_friction_n_m_s_rad
    P_KINEMATIC  # kinematic
    P_WALL_X0  # wall_x0_m
    P_WALL_Y0  # wall_y0_m
    P_WALL_X1  # wall_x1_m
    P_WALL_Y1  # wall_y1_m
    P_EXTERNAL  # external
    P_PIN_GOAL  # pin_goal
    P_YIELD  # yield_to_crossing
    P_DODGE_TAPER  # dodge_taper_m
    P_DODGE_AT_REST  # dodge_at_rest
    P_SHIELD  # shield_enabled
    P_CATCH_UP  # catch_up
    P_BLOCKED_STANDOFF  # blocked_standoff_m
    P_TORQUE_RESPONSE  # shield_torque_response
    P_SHIELD_TURN  # shield_turn_s
    P_SHIELD_STEP  # shield_step_s
    P_SHIELD_GRID  # shield_grid
    P_SHIELD_LATER  # shield_later_credit_m_s
    P_SHIELD_CLEARANCE  # shield_static_clearance_m
    P_SHIELD_FLOOR  # shield_static_floor_m
    P_SHIELD_HOLD  # shield_hold
    P_SHIELD_HOLD_GAP  # shield_hold_gap_m
    P_SHIELD_BLOCKS  # shield_escape_blocks
    P_SHIELD_FLEET_BLOCKS  # shield_escape_fleet_blocks
    P_SHIELD_SWITCHES  # shield_escape_switches
    P_SHIELD_SWITCH_0  # shield_escape_switch_0
    P_SHIELD_SWITCH_1  # shield_escape_switch_1
    P_SHIELD_SWITCH_2  # shield_escape_switch_2
    P_SHIELD_SWITCH_3  # shield_escape_switch_3
    P_SHIELD_SWITCH_4  # shield_escape_switch_4
    P_COUNT

# One row of the robot matrix (RobotArrays.matrix: the RobotParams fields in order; radius = body / 2).
cdef enum:  # RobotColumn
    R_TRACK
    R_BODY
    R_WHEEL
    R_MASS
    R_IZ
    R_IY
    R_VMAX
    R_UMAX
    R_AMAX
    R_ACCEL
    R_COUNT

# The tracker's float state columns (Tracker.state_f).
cdef enum:  # FloatColumn
    F_T
    F_PREV_X
    F_PREV_Y
    F_PREV_UX
    F_PREV_UY
    F_HEADING_GOAL
    F_PROGRESS
    F_WINDOW_START
    F_COMMANDED
    F_SHIELD_R
    F_SHIELD_L
    F_PLAN_R
    F_PLAN_L
    F_PLAN_S
    F_PLAN_SEARCHED
    F_COUNT

# The tracker's integer state columns (Tracker.state_i).
cdef enum:  # IntColumn
    I_K
    I_NSEG
    I_STATUS
    I_WINDOW_TICKS
    I_WINDOW_K
    I_SHIELDING
    I_BLOCKED_BY_MOVING
    I_COUNT

# tracker.Status.
cdef enum:  # Status
    ST_IDLE
    ST_FOLLOWING
    ST_AVOIDING
    ST_BLOCKED
    ST_GOAL

# The outputs per robot.
cdef enum:  # Output
    O_VR
    O_VL
    O_TAU_R
    O_TAU_L
    O_RESIDUAL
    O_COUNT

# The nearest contacts per robot, by kind, with the index of what was nearest.
cdef enum:  # Contact
    C_STATIC
    C_STATIC_INDEX
    C_WALL
    C_MOVING
    C_MOVING_INDEX
    C_ROBOT
    C_ROBOT_INDEX
    C_COUNT
