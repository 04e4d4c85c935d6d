# The one place the tick's buffers are laid out: the parameter vector, the robot matrix, the tracker's
# and the shield's state columns, the statuses and the outputs. Compiled modules cimport these enums;
# interpreted, fingerdrive.online.layout reads this file. A comment after a member names it on the
# Python side: a parameter's TrackerParams, SchemaParams, ShieldParams (shield_*:
# ShieldParams.engine_values) or controller field, a state column's name in the Tracker.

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
    P_ORCA  # orca
    P_ORCA_DISCS  # orca_discs
    P_PLANNED  # planned_clearance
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

# The tracker's float state columns (Tracker.state_f), with their names there.
cdef enum:  # FloatColumn
    F_T  # t
    F_PREV_X  # prev_x_m
    F_PREV_Y  # prev_y_m
    F_PREV_UX  # prev_ux
    F_PREV_UY  # prev_uy
    F_HEADING_GOAL  # heading_goal_rad
    F_PROGRESS  # progress_m
    F_WINDOW_START  # window_start_m
    F_COMMANDED  # commanded_m
    F_BEND_V2  # bend_speed2_m2_s2
    F_BEND_SLOWEST  # bend_slowest_m_s
    F_BEND_FROM  # bend_from_m
    F_SIGN_R  # right_wheel_sign
    F_SIGN_L  # left_wheel_sign
    F_SINCE_R  # right_wheel_reversed_s
    F_SINCE_L  # left_wheel_reversed_s
    F_BACK_X  # back_from_x_m
    F_BACK_Y  # back_from_y_m
    F_COUNT

# The tracker's integer state columns (Tracker.state_i), with their names there.
cdef enum:  # IntColumn
    I_K  # k
    I_NSEG  # n_segments
    I_STATUS  # status
    I_WINDOW_TICKS  # window_ticks
    I_WINDOW_K  # window_k
    I_BLOCKED_BY_MOVING  # blocked_by_moving
    I_RETURNING  # returning
    I_COUNT

# The shield's own state (Tracker.shield_state), with its names there: whether it replaced the
# command last tick and the pair it sent, and the escape under way or searched for (its second pair,
# the time left on its first, the blocks searched).
cdef enum:  # ShieldColumn
    S_ACTED  # acted
    S_LAST_R  # last_right_m_s
    S_LAST_L  # last_left_m_s
    S_PLAN_R  # next_right_m_s
    S_PLAN_L  # next_left_m_s
    S_PLAN_S  # switch_s
    S_PLAN_SEARCHED  # searched
    S_COUNT

# I_RETURNING: not on the way back to the goal (goal_left), or on it forwards or backwards.
cdef enum:  # Returning
    RETURNING_NO
    RETURNING_FORWARDS
    RETURNING_BACKWARDS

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
