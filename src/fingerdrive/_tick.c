/*
 * One 5 ms tick of the whole fleet, compiled: the tracker (eq. 5 advance, eq. 7 rewrite, motor
 * schemas, eqs. 8-10), the wheel PD with its speed governor, the plant (Table I dynamics by RK4, or
 * the kinematic arc) and the contact checks.
 *
 * The vectorised NumPy code in tracker.py, motor_schemas.py, world.py and dynamics.py is the
 * reference; this file computes the same quantities in the same order, robot by robot, because a
 * NumPy call costs about a microsecond whatever its size and a tick is a few hundred of them: one
 * robot's tick must stay near 100 us and a thousand robots' within the 5 ms period. The tests run
 * both engines side by side. Other robots are found through a hash grid rebuilt every tick, so the
 * cost grows with the robots nearby, not with the fleet.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

/* Parameter vector, in the order of fingerdrive.sim._TICK_PARAMS. */
enum {
    P_DT, P_HEADING_TIME, P_CLOSED_FORM, P_PROPAGATE, P_DS_COMMANDED, P_GOAL_RADIUS, P_GOAL_DECEL,
    P_GOAL_TOLERANCE, P_OBSTACLE_BRAKE, P_CREEP, P_BLOCKED_AFTER, P_BLOCKED_PROGRESS, P_PATH_GAIN,
    P_OBSTACLE_GAIN, P_INFLUENCE, P_SAFETY_MARGIN, P_SWIRL, P_WALL_INFLUENCE, P_MAP_INFLUENCE,
    P_DODGE_GAIN, P_DODGE_RANGE, P_HORIZON, P_MIN_TIME, P_DODGE_MARGIN, P_REPEL_ZONE, P_KP, P_KD,
    P_MAX_LAG, P_PD_VELOCITY, P_SUBSTEPS, P_FRICTION, P_KINEMATIC, P_WALL_X0, P_WALL_Y0, P_WALL_X1,
    P_WALL_Y1, P_EXTERNAL, P_PIN_GOAL, P_YIELD, P_DODGE_TAPER, P_DODGE_AT_REST, P_SHIELD, P_CATCH_UP,
    P_BLOCKED_STANDOFF, P_TORQUE_RESPONSE, P_SHIELD_TURN, P_COUNT
};
static const char *PARAM_NAMES[P_COUNT] = {
    "dt_s", "heading_time_s", "closed_form", "propagate_joints", "ds_commanded", "goal_radius_m",
    "goal_decel_m_s2", "goal_tolerance_m", "obstacle_brake_m_s2", "creep_speed_m_s", "blocked_after_s",
    "blocked_progress_m", "path_gain", "obstacle_gain", "influence_m", "safety_margin_m", "swirl",
    "wall_influence_m", "map_influence_m", "dodge_gain", "dodge_range_m", "horizon_s", "min_time_s",
    "dodge_margin_m", "repel_zone", "kp_n_m_rad", "kd_n_m_s_rad", "max_lag_rad", "pd_velocity",
    "substeps", "wheel_friction_n_m_s_rad", "kinematic", "wall_x0_m", "wall_y0_m", "wall_x1_m",
    "wall_y1_m", "external", "pin_goal", "yield_to_crossing", "dodge_taper_m", "dodge_at_rest", "shield",
    "catch_up", "blocked_standoff_m", "torque_response", "shield_turn_s",
};
/* The least Bernstein weight eq. (7) divides by when the goal is pinned, and where B_2 falls to it.
 * A define that mirrors a Python constant names it (tests/test_sim.py compares them). */
#define PIN_MIN_WEIGHT 0.05            /* tracker._PIN_MIN_WEIGHT */
#define PIN_LAST_T 0.9827428545280977  /* tracker._PIN_LAST_T */
/* Per-robot parameters (RobotArrays.matrix: the RobotParams fields in order; radius = body / 2). */
enum { R_TRACK, R_BODY, R_WHEEL, R_MASS, R_IZ, R_IY, R_VMAX, R_UMAX, R_AMAX, R_ACCEL, R_COUNT };
/* Tracker state columns (fingerdrive.tracker: _F_COLUMNS, _I_COLUMNS). */
enum {
    F_T, F_PREV_X, F_PREV_Y, F_PREV_UX, F_PREV_UY, F_HEADING_GOAL, F_PROGRESS, F_WINDOW_START, F_COMMANDED, F_SHIELD_R,
    F_SHIELD_L, F_PLAN_R, F_PLAN_L, F_PLAN_S, F_PLAN_SEARCHED, F_COUNT
};
enum { I_K, I_NSEG, I_STATUS, I_WINDOW_TICKS, I_WINDOW_K, I_SHIELDING, I_COUNT };
enum { ST_IDLE, ST_FOLLOWING, ST_AVOIDING, ST_BLOCKED, ST_GOAL };
/* Outputs per robot. */
enum { O_VR, O_VL, O_TAU_R, O_TAU_L, O_RESIDUAL, O_COUNT };
enum { C_STATIC, C_STATIC_INDEX, C_WALL, C_MOVING, C_MOVING_INDEX, C_ROBOT, C_ROBOT_INDEX, C_COUNT };

#define S_MIN_M 1e-6                              /* arclength.S_MIN_M */
#define SECTORS 8                                 /* world.SECTORS */
#define INSIDE_MARGIN_FACTOR 1e3                  /* motor_schemas._INSIDE_MARGIN_FACTOR */
#define HEAD_ON_M 0.05                            /* motor_schemas._HEAD_ON_M */
#define GOAL_CRAWL_M_S 0.05                       /* tracker._GOAL_CRAWL_M_S */
#define CROSSING_SIN 0.5                          /* motor_schemas._CROSSING_SIN */
#define YIELD_FLOOR_M_S 0.01                      /* motor_schemas._YIELD_FLOOR_M_S */
#define YIELD_BISECTIONS 24                       /* motor_schemas._YIELD_BISECTIONS */
#define RELEASE_GIL_ROBOTS 64
#define REST_STRAIGHT_RAD (M_PI / 3.0)            /* tracker._REST_STRAIGHT_RAD */
#define BACK_OFF_COS 0.5                          /* tracker._BACK_OFF_COS */

static const double GL_X[5] = {0.04691007703066802, 0.23076534494715845, 0.5, 0.7692346550528415,
                               0.9530899229693319};
static const double GL_W[5] = {0.11846344252809454, 0.2393143352496832, 0.28444444444444444,
                               0.2393143352496832, 0.11846344252809454};

/* len2d() guards against overflow at ~50 ns a call; coordinates here are metres, so the plain root. */
static inline double len2d(double x, double y) { return sqrt(x * x + y * y); }
static inline double min2(double a, double b) { return a < b ? a : b; }
static inline double max2(double a, double b) { return a > b ? a : b; }
static inline double clamp(double x, double lo, double hi) { return x < lo ? lo : (x > hi ? hi : x); }
/* An angle in [-pi, pi) (tracker._wrap_pi). */
static inline double wrap_pi(double a)
{
    double t = fmod(a + M_PI, 2.0 * M_PI);
    return (t < 0 ? t + 2.0 * M_PI : t) - M_PI;
}

/* ---- Bezier segment s = P0..P3, 8 doubles ---- */

static void bz_eval(const double *s, double t, double *out)
{
    double u = 1.0 - t;
    for (int d = 0; d < 2; ++d)
        out[d] = u * u * u * s[d] + 3.0 * u * u * t * s[2 + d] + 3.0 * u * t * t * s[4 + d] + t * t * t * s[6 + d];
}

static void bz_d1(const double *s, double t, double *out)
{
    double u = 1.0 - t;
    for (int d = 0; d < 2; ++d)
        out[d] = 3.0 * (u * u * (s[2 + d] - s[d]) + 2.0 * u * t * (s[4 + d] - s[2 + d]) + t * t * (s[6 + d] - s[4 + d]));
}

static void bz_d2(const double *s, double t, double *out)
{
    for (int d = 0; d < 2; ++d)
        out[d] = 6.0 * ((1.0 - t) * (s[4 + d] - 2.0 * s[2 + d] + s[d]) + t * (s[6 + d] - 2.0 * s[4 + d] + s[2 + d]));
}

static double bz_speed(const double *s, double t)
{
    double d[2];
    bz_d1(s, t, d);
    return len2d(d[0], d[1]);
}

/* Composite 5-point Gauss-Legendre length of s from a to b (arclength.partial_length). */
static double partial_length(const double *s, double a, double b, int sub)
{
    double c[2], bb[2], aa[2];
    for (int d = 0; d < 2; ++d) {
        c[d] = 3.0 * (s[2 + d] - s[d]);
        bb[d] = 3.0 * (s[4 + d] - s[2 + d]) - c[d];
        aa[d] = s[6 + d] - s[d] - bb[d] - c[d];
    }
    double h = (b - a) / sub, total = 0.0;
    for (int i = 0; i < sub; ++i)
        for (int j = 0; j < 5; ++j) {
            double tn = a + h * (i + GL_X[j]);
            double dx = (3.0 * aa[0] * tn + 2.0 * bb[0]) * tn + c[0];
            double dy = (3.0 * aa[1] * tn + 2.0 * bb[1]) * tn + c[1];
            total += len2d(dx, dy) * GL_W[j];
        }
    return total * h;
}

static double rk4_step(const double *s, double t, double h)
{
    double f1 = 1.0 / max2(bz_speed(s, t), S_MIN_M);
    double f2 = 1.0 / max2(bz_speed(s, t + 0.5 * h * f1), S_MIN_M);
    double f3 = 1.0 / max2(bz_speed(s, t + 0.5 * h * f2), S_MIN_M);
    double f4 = 1.0 / max2(bz_speed(s, t + h * f3), S_MIN_M);
    return t + h * (f1 + 2.0 * f2 + 2.0 * f3 + f4) / 6.0;
}

static double corrected_step(const double *s, double t, double ds)
{
    double tn = clamp(rk4_step(s, t, ds), t, 1.0);
    for (int i = 0; i < 3; ++i) {
        double measured = partial_length(s, t, tn, 4);
        double speed = max2(bz_speed(s, tn), S_MIN_M);
        tn = clamp(tn + (ds - measured) / speed, t, 1.0);
    }
    return tn;
}

/* arclength.advance for one robot: segs is its (cap, 4, 2) block. Returns 1 at the end of the path. */
static int advance(const double *segs, int64_t *k, double *t, double ds, int64_t last)
{
    double left = max2(ds, 0.0);
    while (left > 0) {
        const double *s = segs + 8 * *k;
        double remaining = partial_length(s, *t, 1.0, 8);
        if (left < remaining) {
            *t = corrected_step(s, *t, left);
            return 0;
        }
        left -= remaining;
        if (*k >= last) {
            *t = 1.0;
            return 1;
        }
        *k += 1;
        *t = 0.0;
    }
    return 0;
}

/* arclength.nearest_ahead for one segment: Newton on g(t) = (p(t) - P) . p'(t) from t, kept in [t, 1]. */
static double nearest_ahead(const double *s, double t, const double *p)
{
    double start = t;
    for (int i = 0; i < 3; ++i) {
        double b[2], d1[2], d2[2];
        bz_eval(s, t, b);
        bz_d1(s, t, d1);
        bz_d2(s, t, d2);
        double rx = b[0] - p[0], ry = b[1] - p[1];
        double g = rx * d1[0] + ry * d1[1];
        double gp = d1[0] * d1[0] + d1[1] * d1[1] + rx * d2[0] + ry * d2[1];
        if (gp > 0)
            t = clamp(t - g / gp, start, 1.0);
    }
    return t;
}

/* ---- Static obstacles: nearest surface point and signed distance per column ---- */

typedef struct {
    const double *circles;
    Py_ssize_t n_circles;
    const double *edges; /* ax, ay, bx, by, owner */
    Py_ssize_t n_edges, n_polygons;
    const double *grid_nearest, *grid_dist;
    Py_ssize_t grid_rows, grid_cols;
    double grid_res, grid_ox, grid_oy;
    int has_grid;
    double wx0, wy0, wx1, wy1;
    const double *moving; /* x, y, vx, vy, r */
    Py_ssize_t n_moving;
} World;

static Py_ssize_t n_static(const World *w)
{
    return w->n_circles + w->n_polygons + (w->has_grid ? SECTORS : 0) + 1;
}

/* Fills surf (M x 2), dist (M), influence (M), object (M) for point p (world.World.static_surfaces). */
static void static_surfaces(const World *w, const double *par, const double *p, double *surf, double *dist,
                            double *influence, int *object)
{
    Py_ssize_t m = 0;
    for (Py_ssize_t c = 0; c < w->n_circles; ++c, ++m) {
        const double *ci = w->circles + 3 * c;
        double dx = p[0] - ci[0], dy = p[1] - ci[1], norm = len2d(dx, dy);
        double ux = norm > 0 ? dx / norm : 1.0, uy = norm > 0 ? dy / norm : 0.0;
        surf[2 * m] = ci[0] + ux * ci[2];
        surf[2 * m + 1] = ci[1] + uy * ci[2];
        dist[m] = norm - ci[2];
        influence[m] = par[P_INFLUENCE];
        object[m] = 1;
    }
    for (Py_ssize_t q = 0; q < w->n_polygons; ++q, ++m) {
        double best = INFINITY, fx = 0, fy = 0;
        int crossings = 0;
        for (Py_ssize_t e = 0; e < w->n_edges; ++e) {
            const double *ed = w->edges + 5 * e;
            if ((Py_ssize_t)ed[4] != q)
                continue;
            double abx = ed[2] - ed[0], aby = ed[3] - ed[1];
            double lam = clamp(((p[0] - ed[0]) * abx + (p[1] - ed[1]) * aby) / max2(abx * abx + aby * aby, 1e-300), 0.0, 1.0);
            double footx = ed[0] + lam * abx, footy = ed[1] + lam * aby;
            double d = len2d(p[0] - footx, p[1] - footy);
            if (d < best) {
                best = d;
                fx = footx;
                fy = footy;
            }
            if ((ed[1] > p[1]) != (ed[3] > p[1])) {
                double xc = ed[0] + (p[1] - ed[1]) * abx / (ed[3] != ed[1] ? ed[3] - ed[1] : 1.0);
                if (p[0] < xc)
                    crossings++;
            }
        }
        surf[2 * m] = fx;
        surf[2 * m + 1] = fy;
        dist[m] = (crossings % 2 ? -1.0 : 1.0) * best;
        influence[m] = par[P_INFLUENCE];
        object[m] = 1;
    }
    if (w->has_grid) {
        Py_ssize_t col = (Py_ssize_t)floor((p[0] - w->grid_ox) / w->grid_res);
        Py_ssize_t row = w->grid_rows - 1 - (Py_ssize_t)floor((p[1] - w->grid_oy) / w->grid_res);
        col = col < 0 ? 0 : (col >= w->grid_cols ? w->grid_cols - 1 : col);
        row = row < 0 ? 0 : (row >= w->grid_rows ? w->grid_rows - 1 : row);
        const double *cn = w->grid_nearest + (row * w->grid_cols + col) * SECTORS * 2;
        const double *cd = w->grid_dist + (row * w->grid_cols + col) * SECTORS;
        double half = 0.5 * w->grid_res;
        for (int k = 0; k < SECTORS; ++k, ++m) {
            influence[m] = par[P_MAP_INFLUENCE];
            object[m] = 0;
            if (!isfinite(cd[k])) {
                surf[2 * m] = p[0];
                surf[2 * m + 1] = p[1];
                dist[m] = INFINITY;
                continue;
            }
            double dx = p[0] - cn[2 * k], dy = p[1] - cn[2 * k + 1], norm = len2d(dx, dy);
            double ux = norm > 0 ? dx / norm : 0.0, uy = norm > 0 ? dy / norm : 0.0;
            surf[2 * m] = cn[2 * k] + ux * half;
            surf[2 * m + 1] = cn[2 * k + 1] + uy * half;
            dist[m] = norm - half;
        }
    }
    /* The workspace edge: nearest of left, bottom, right, top (ties: the first, as argmin). */
    double gaps[4] = {p[0] - w->wx0, p[1] - w->wy0, w->wx1 - p[0], w->wy1 - p[1]};
    int side = 0;
    for (int i = 1; i < 4; ++i)
        if (gaps[i] < gaps[side])
            side = i;
    surf[2 * m] = p[0];
    surf[2 * m + 1] = p[1];
    if (side == 0)
        surf[2 * m] = w->wx0;
    else if (side == 1)
        surf[2 * m + 1] = w->wy0;
    else if (side == 2)
        surf[2 * m] = w->wx1;
    else
        surf[2 * m + 1] = w->wy1;
    dist[m] = gaps[side];
    influence[m] = par[P_WALL_INFLUENCE];
    object[m] = 0;
}

/* ---- Motor schemas for one robot and one obstacle surface ---- */

typedef struct {
    double vx, vy;    /* summed vector */
    double strongest; /* largest magnitude */
    double stop;      /* stopping-speed limit */
} Avoid;

static void avoid_one(Avoid *acc, const double *p, const double *surface, double distance, double S, double margin,
                      double gain, const double *heading_unit, int swirl, const double *robot_heading, double brake)
{
    double ax = p[0] - surface[0], ay = p[1] - surface[1], norm = len2d(ax, ay);
    double ux = norm > 0 ? ax / norm : 0.0, uy = norm > 0 ? ay / norm : 0.0;
    if (distance < 0) {
        ux = -ux;
        uy = -uy;
    }
    double mag = distance > S ? 0.0
                              : (distance > margin ? gain * (S - distance) / max2(S - margin, 1e-12) : INSIDE_MARGIN_FACTOR * gain);
    acc->vx += mag * ux;
    acc->vy += mag * uy;
    if (heading_unit != NULL && swirl) {
        double ahead = -(ux * heading_unit[0] + uy * heading_unit[1]);
        double side = ux * heading_unit[1] - uy * heading_unit[0];
        double sign = side > 0 ? 1.0 : -1.0;
        double sw = min2(mag, gain) * clamp(ahead, 0.0, 1.0);
        acc->vx += sw * (-uy) * sign;
        acc->vy += sw * ux * sign;
    }
    acc->strongest = max2(acc->strongest, mag);
    if (brake > 0) {
        double closing = -(ux * robot_heading[0] + uy * robot_heading[1]);
        if (closing > 1e-3 && distance <= S) {
            double room = max2(distance - margin, 0.0);
            acc->stop = min2(acc->stop, sqrt(2.0 * brake * room) / max2(closing, 1e-3));
        }
    }
}

/* Scratch rows for static_surfaces, and what only this robot senses (its laser scan: static discs,
 * avoided like the map's circles), rows of 3 (x, y, r) from sensed_from to sensed_to. */
typedef struct {
    double *surf, *dist, *influence;
    int *object;
    const double *sensed;
    int64_t sensed_from, sensed_to;
} Statics;

/* The nearest surface point of a sensed disc so (x, y, r) to p, and the distance to it (< 0 inside). */
static double sensed_surface(const double *so, const double *p, double *surface)
{
    double ax = p[0] - so[0], ay = p[1] - so[1], dc = len2d(ax, ay);
    surface[0] = so[0] + (dc > 0 ? ax / dc : 1.0) * so[2];
    surface[1] = so[1] + (dc > 0 ? ay / dc : 0.0) * so[2];
    return dc - so[2];
}

/* Static column m, once static_surfaces has filled st: its nearest surface point and signed distance.
 * The columns past the world's M are the discs this robot senses. */
static double column_surface(const Statics *st, const double *p, Py_ssize_t m, Py_ssize_t M, double *surface)
{
    if (m < M) {
        surface[0] = st->surf[2 * m];
        surface[1] = st->surf[2 * m + 1];
        return st->dist[m];
    }
    return sensed_surface(st->sensed + 3 * (st->sensed_from + m - M), p, surface);
}

/* avoid_one over every static obstacle and sensed disc at p. */
static void avoid_statics(Avoid *acc, const World *w, const Statics *st, const double *par, const double *p, double margin,
                          const double *swirl_up, const double *heading, double brake)
{
    static_surfaces(w, par, p, st->surf, st->dist, st->influence, st->object);
    Py_ssize_t M = n_static(w);
    for (Py_ssize_t m = 0; m < M; ++m)
        avoid_one(acc, p, st->surf + 2 * m, st->dist[m], st->influence[m], margin, par[P_OBSTACLE_GAIN], swirl_up,
                  st->object[m], heading, brake);
    for (int64_t q = st->sensed_from; q < st->sensed_to; ++q) {
        double surface[2], d = sensed_surface(st->sensed + 3 * q, p, surface);
        avoid_one(acc, p, surface, d, par[P_INFLUENCE], margin, par[P_OBSTACLE_GAIN], swirl_up, 1, heading, brake);
    }
}

/* Whether a disc at offset -(ax, ay) from the robot moves towards it: braking cannot keep clear of that. */
static int approaching(double ax, double ay, const double *v_o) { return v_o[0] * ax + v_o[1] * ay > 0.0; }

/* Dodge one moving disc (motor_schemas.dodge). Adds to (vx, vy); returns t* if active, else inf. */
static double dodge_one(double *vx, double *vy, const double *p, const double *v_r, double r_r, const double *o,
                        const double *v_o, double r_o, const double *u_path, const double *par, double margin)
{
    double rx = o[0] - p[0], ry = o[1] - p[1];
    double wx = v_o[0] - v_r[0], wy = v_o[1] - v_r[1];
    double w2 = wx * wx + wy * wy;
    double t_star = -(rx * wx + ry * wy) / (w2 > 1e-9 ? w2 : 1.0);
    double cx = rx + wx * t_star, cy = ry + wy * t_star;
    double d_star = len2d(cx, cy);
    double zone = r_r + r_o + par[P_DODGE_MARGIN];
    double dist = len2d(rx, ry);
    double taper = par[P_DODGE_TAPER];
    int active = dist <= par[P_DODGE_RANGE] && w2 > 1e-9 && t_star > 0 && t_star <= par[P_HORIZON] && d_star <= zone + taper;
    if (!active)
        return INFINITY;
    double urgency = clamp((par[P_HORIZON] - t_star) / (par[P_HORIZON] - par[P_MIN_TIME]), 0.0, 1.0);
    double fade = d_star <= zone ? 1.0 : (zone + taper - d_star) / taper;
    double mag = par[P_DODGE_GAIN] * (t_star < par[P_MIN_TIME] ? 1.0 : urgency) * fade;
    if (par[P_REPEL_ZONE] == 0.0) {
        double vo_norm = len2d(v_o[0], v_o[1]);
        double bx, by;
        if (vo_norm > 1e-6) {
            bx = v_o[0] / vo_norm;
            by = v_o[1] / vo_norm;
        } else {
            double wn = len2d(wx, wy);
            bx = wn > 0 ? wx / wn : 0.0;
            by = wn > 0 ? wy / wn : 0.0;
        }
        double nx = -by, ny = bx;
        double offset = -(nx * rx + ny * ry);
        double toward = nx * u_path[0] + ny * u_path[1];
        double sign = fabs(offset) < HEAD_ON_M ? (toward >= 0 ? 1.0 : -1.0) : (offset > 0 ? 1.0 : (offset < 0 ? -1.0 : 0.0));
        *vx += mag * sign * nx;
        *vy += mag * sign * ny;
    } else {
        double ts = max2(t_star, 0.0);
        double centre_x = p[0] + v_r[0] * ts, centre_y = p[1] + v_r[1] * ts;
        double ax = p[0] - centre_x, ay = p[1] - centre_y, an = len2d(ax, ay);
        double ux = an > 0 ? ax / an : 0.0, uy = an > 0 ? ay / an : 0.0;
        double sd = an - zone, S = par[P_INFLUENCE];
        double rep = sd > S ? 0.0 : (sd > margin ? (S - sd) / max2(S - margin, 1e-12) : INSIDE_MARGIN_FACTOR);
        *vx += par[P_DODGE_GAIN] * rep * fade * ux;
        *vy += par[P_DODGE_GAIN] * rep * fade * uy;
    }
    return t_star;
}

/* motor_schemas._in_velocity_obstacle: driving at v along h meets the zone within 1 / s0 seconds. */
static int in_velocity_obstacle(double v, const double *h, double rx, double ry, const double *v_o, double a, double s0)
{
    double wx = v * h[0] - v_o[0], wy = v * h[1] - v_o[1];
    double wr = wx * rx + wy * ry;
    double s = max2(wr / a, s0);
    return a * s * s - 2.0 * wr * s + (wx * wx + wy * wy) <= 0.0;
}

/* motor_schemas.yield_speed for one obstacle: the speed to yield at, or inf if it is not yielded to. */
static double yield_one(const double *p, const double *h, double r_r, const double *o, const double *v_o, double r_o,
                        double vmax, const double *par)
{
    double rx = o[0] - p[0], ry = o[1] - p[1];
    double zone = r_r + r_o + par[P_DODGE_MARGIN];
    double dist2 = rx * rx + ry * ry, a = dist2 - zone * zone;
    double speed_o = len2d(v_o[0], v_o[1]);
    if (!(a > 0) || dist2 > par[P_DODGE_RANGE] * par[P_DODGE_RANGE] || !(speed_o > 1e-6) ||
        !(fabs(h[0] * v_o[1] - h[1] * v_o[0]) > CROSSING_SIN * speed_o))
        return INFINITY;
    double s0 = 1.0 / par[P_HORIZON];
    if (!in_velocity_obstacle(vmax, h, rx, ry, v_o, a, s0) || in_velocity_obstacle(0.0, h, rx, ry, v_o, a, s0))
        return INFINITY;
    double lo = 0.0, hi = vmax;
    for (int b = 0; b < YIELD_BISECTIONS; ++b) {
        double mid = 0.5 * (lo + hi);
        if (in_velocity_obstacle(mid, h, rx, ry, v_o, a, s0))
            hi = mid;
        else
            lo = mid;
    }
    return max2(lo, YIELD_FLOOR_M_S);
}

/* One robot meeting moving discs (the world's and the other robots): its context and what it sums. */
typedef struct {
    const double *p, *heading, *up, *vel, *par;
    const double *swirl_up; /* up, or NULL without the swirl */
    double radius, vmax, margin, brake;
    int yield, at_rest;
    Avoid *acc;
    double dvx, dvy, soonest, yield_limit;
} Meeting;

/* The nearest surface point of a moving disc (centre o, radius r_o) to p, its centre if the two
 * coincide, and the distance to it (tracker._moving_surfaces). */
static double moving_surface(const double *o, double r_o, const double *p, double *surface)
{
    double ax = p[0] - o[0], ay = p[1] - o[1], dc = len2d(ax, ay);
    surface[0] = o[0] + (dc > 0 ? ax / dc : 0.0) * r_o;
    surface[1] = o[1] + (dc > 0 ? ay / dc : 0.0) * r_o;
    return dc - r_o;
}

/* One moving disc: yielded to (then neither dodged nor pushed away from, as it passes in front), or
 * avoided and dodged; braking only if it does not come towards the robot. A robot at rest is not
 * pushed away from a disc that comes at it either: that push is along the disc's own path. */
static void meet_disc(Meeting *m, const double *o, const double *v_o, double r_o, int is_robot)
{
    const double *p = m->p, *par = m->par;
    if (m->yield) {
        double y = yield_one(p, m->heading, m->radius, o, v_o, r_o, m->vmax, par);
        if (isfinite(y)) {
            m->yield_limit = min2(m->yield_limit, y);
            return;
        }
    }
    double surface[2], distance = moving_surface(o, r_o, p, surface);
    int coming = approaching(p[0] - o[0], p[1] - o[1], v_o);
    if (!(m->at_rest && coming))
        avoid_one(m->acc, p, surface, distance, par[P_INFLUENCE], m->margin, par[P_OBSTACLE_GAIN], m->swirl_up, 1,
                  m->heading, coming ? 0.0 : m->brake);
    /* Robots see a robot at rest and keep clear: it steps out of the way of the others only. */
    if (!(m->at_rest && is_robot))
        m->soonest = min2(m->soonest, dodge_one(&m->dvx, &m->dvy, p, m->vel, m->radius, o, v_o, r_o, m->up, par, m->margin));
}

/* ---- Neighbour grid over robot positions ---- */

typedef struct {
    Py_ssize_t *head, *next;
    Py_ssize_t size; /* power of two */
    double cell;
} Grid;

static Py_ssize_t cell_hash(int64_t cx, int64_t cy, Py_ssize_t size)
{
    uint64_t h = (uint64_t)cx * 0x9E3779B97F4A7C15ULL ^ (uint64_t)cy * 0xC2B2AE3D27D4EB4FULL;
    return (Py_ssize_t)((h ^ (h >> 29)) & (uint64_t)(size - 1));
}

static int grid_build(Grid *g, const double *x, const double *y, Py_ssize_t n, double cell)
{
    g->size = 1;
    while (g->size < 2 * n)
        g->size <<= 1;
    g->cell = cell;
    /* Raw allocator: the contacts rebuild the grid with the GIL released, and the object allocator
     * (PyMem_Malloc) must not be called without it; doing so corrupted the heap under load. */
    g->head = PyMem_RawMalloc((size_t)g->size * sizeof(Py_ssize_t));
    g->next = PyMem_RawMalloc((size_t)(n > 0 ? n : 1) * sizeof(Py_ssize_t));
    if (g->head == NULL || g->next == NULL)
        return -1;
    for (Py_ssize_t i = 0; i < g->size; ++i)
        g->head[i] = -1;
    for (Py_ssize_t i = 0; i < n; ++i) {
        Py_ssize_t b = cell_hash((int64_t)floor(x[i] / cell), (int64_t)floor(y[i] / cell), g->size);
        g->next[i] = g->head[b];
        g->head[b] = i;
    }
    return 0;
}

static void grid_free(Grid *g)
{
    PyMem_RawFree(g->head);
    PyMem_RawFree(g->next);
    g->head = g->next = NULL;
}

/* The robots other than i in the 3x3 cells round p (x, y: the positions the grid was built from), in the
 * grid's order, written to out (room for every robot); returns how many. */
static Py_ssize_t grid_near(const Grid *g, const double *x, const double *y, const double *p, Py_ssize_t i,
                            Py_ssize_t *out)
{
    double cell = g->cell;
    Py_ssize_t k = 0;
    int64_t cx = (int64_t)floor(p[0] / cell), cy = (int64_t)floor(p[1] / cell);
    for (int64_t ox = -1; ox <= 1; ++ox)
        for (int64_t oy = -1; oy <= 1; ++oy)
            for (Py_ssize_t jj = g->head[cell_hash(cx + ox, cy + oy, g->size)]; jj >= 0; jj = g->next[jj])
                if (jj != i && (int64_t)floor(x[jj] / cell) == cx + ox && (int64_t)floor(y[jj] / cell) == cy + oy)
                    out[k++] = jj;
    return k;
}

/* Robot i and the others, as they were before the plant moved: positions rx, ry, velocities rvx, rvy,
 * radii rr, in a grid; near is scratch for grid_near. */
typedef struct {
    const Grid *g;
    Py_ssize_t i;
    const double *rx, *ry, *rvx, *rvy, *rr;
    const unsigned char *fleeing; /* the robots the shield steered last tick; NULL: none did */
    Py_ssize_t *near;
} Neighbours;

/* Robot i meets the world's moving discs (rows of 5: x, y, vx, vy, r) and the other robots of the 3x3
 * cells round it. */
static void meet_all(Meeting *m, const double *moving, Py_ssize_t n_moving, const Neighbours *nb)
{
    for (Py_ssize_t q = 0; q < n_moving; ++q) {
        const double *mo = moving + 5 * q;
        meet_disc(m, mo, mo + 2, mo[4], 0);
    }
    Py_ssize_t k = grid_near(nb->g, nb->rx, nb->ry, m->p, nb->i, nb->near);
    for (Py_ssize_t a = 0; a < k; ++a) {
        Py_ssize_t jj = nb->near[a];
        double o_p[2] = {nb->rx[jj], nb->ry[jj]}, o_v[2] = {nb->rvx[jj], nb->rvy[jj]};
        meet_disc(m, o_p, o_v, nb->rr[jj], 1);
    }
}

/* dynamics._body_inertia: the mass and yaw inertia the wheel torques drive, the wheels' own included. */
static void body_inertia(const double *rp, double *mass, double *inertia)
{
    double r = rp[R_WHEEL];
    *mass = rp[R_MASS] + 2.0 * rp[R_IY] / (r * r);
    *inertia = rp[R_IZ] + rp[R_IY] * rp[R_TRACK] * rp[R_TRACK] / (2.0 * r * r);
}

/* dynamics.wheel_coupling: the wheel accelerations phi''_r = a tau_r + b tau_l, phi''_l = b tau_r + a tau_l,
 * rad/s^2 per N m. */
static void wheel_coupling(const double *rp, double *a, double *b)
{
    double r = rp[R_WHEEL], mass, inertia;
    body_inertia(rp, &mass, &inertia);
    double common = 1.0 / (r * r * mass), differential = rp[R_TRACK] * rp[R_TRACK] / (4.0 * r * r * inertia);
    *a = common + differential;
    *b = common - differential;
}

/* ---- The shield: the last check of the wheel command (fingerdrive.shield) ---- */

#define SHIELD_GRID 9                  /* shield.GRID */
#define SHIELD_STEP_S 0.05             /* shield.STEP_S */
#define SHIELD_LATER_M_S 0.1           /* shield._LATER_M_S */
#define SHIELD_CLOSING_M 1e-9          /* shield._CLOSING_M */
#define SHIELD_STATIC_CLEARANCE_M 0.05 /* shield._STATIC_CLEARANCE_M */
#define SHIELD_STATIC_FLOOR_M 0.025    /* shield._STATIC_FLOOR_M */
#define SHIELD_HOLD 1.0                /* shield._HOLD */
#define SHIELD_HOLD_GAP_M 0.02         /* shield._HOLD_GAP_M */
#define SHIELD_TIE 1e-9                /* shield._TIE */
#define SHIELD_BACKING_M_S 1e-3        /* shield._BACKING_M_S */
#define SHIELD_ROBOT_CONTACT_M 0.0     /* shield._ROBOT_CONTACT_M */
#define SHIELD_SWITCH_STEPS {2, 4, 6, 10, 16} /* shield.ESCAPE_SWITCH_STEPS */
#define SHIELD_ESCAPE_BLOCKS 16               /* shield.ESCAPE_BLOCKS */
#define SHIELD_FLEET_BLOCKS 48                /* shield.ESCAPE_FLEET_BLOCKS */

/* The escape search's blocks over the fleet this tick (shield.ESCAPE_FLEET_BLOCKS): those left, and each
 * robot's share. */
typedef struct {
    int left, share;
} EscapeBudget;

typedef struct {
    const double *p;
    double psi, wheel_r, wheel_l; /* present pose and rim speeds */
    double radius, track, accel, coupling; /* accel, coupling: shield.wheel_accelerations */
    int steps;
    double viable; /* a disc the path ends nearer than this to and still closing on gets no credit */
    const double *discs; /* rows of 5 (x, y, vx, vy, r): the world's discs first, then nearby robots */
    Py_ssize_t n_discs;
    const double *unit, *dist, *allowed; /* per half-plane column: outward normal, distance, least allowed */
    Py_ssize_t n_statics;
    const double *circles; /* rows of 4 (x, y, r, least allowed distance): the circles, judged exactly */
    Py_ssize_t n_circles;
    const World *w;
    double edge_allowed[4]; /* left, bottom, right, top */
} Shield;

/* shield.WheelRamp: the wheels' way from now to command, per wheel (right, left). */
typedef struct {
    double now[2], command[2], first[2], t1, at_t1[2], hold[2], t2[2];
} Ramp;

static double sign_of(double x) { return x > 0 ? 1.0 : (x < 0 ? -1.0 : 0.0); }

/* shield.wheel_ramp */
static Ramp ramp_to(double now_r, double now_l, double cr, double cl, double accel, double coupling)
{
    Ramp m = {{now_r, now_l}, {cr, cl}, {0, 0}, 0, {0, 0}, {0, 0}, {0, 0}};
    double sign[2] = {sign_of(cr - now_r), sign_of(cl - now_l)}, arrive[2];
    for (int j = 0; j < 2; ++j) {
        m.first[j] = accel * sign[j] + coupling * sign[1 - j];
        arrive[j] = fabs(m.command[j] - m.now[j]) / (sign[j] != 0 ? fabs(m.first[j]) : 1.0);
    }
    m.t1 = min2(arrive[0], arrive[1]);
    for (int j = 0; j < 2; ++j) {
        m.at_t1[j] = m.now[j] + m.first[j] * m.t1;
        m.hold[j] = (accel - coupling * coupling / accel) * sign[j];
        m.t2[j] = arrive[j] <= m.t1 ? m.t1
                                     : m.t1 + fabs(m.command[j] - m.at_t1[j]) / (sign[j] != 0 ? fabs(m.hold[j]) : 1.0);
    }
    return m;
}

/* shield.WheelRamp.at: the rim speed of wheel j, t into the ramp. */
static double ramp_at(const Ramp *m, int j, double t)
{
    if (t < m->t1)
        return m->now[j] + m->first[j] * t;
    if (t < m->t2[j])
        return m->at_t1[j] + m->hold[j] * (t - m->t1);
    return m->command[j];
}

/* shield._centrifugal for one pair. */
static void shield_centrifugal(double *r, double *l, double track, double amax)
{
    double v = 0.5 * (*r + *l), om = (*r - *l) / track, lateral = fabs(v * om);
    if (lateral > amax) {
        double scale = sqrt(amax / lateral);
        *r *= scale;
        *l *= scale;
    }
}

/* shield.predict and shield._disc_gaps for one command, (cr, cl) for the first switch_k steps and (br,
 * bl) after (shield._escape; switch_k >= steps: one command): the least gap + later t over the first
 * upto discs; with intrusion, how far the path comes nearer than allowed to a static column or the
 * edge, at worst (shield._intrusion), and with near_floor, the same down to SHIELD_STATIC_FLOOR_M. */
static double shield_path2(const Shield *sh, double cr, double cl, int switch_k, double br, double bl, Py_ssize_t upto,
                           double *intrusion, double *near_floor, double give_up)
{
    double x = sh->p[0], y = sh->p[1], psi = sh->psi;
    Ramp ramp = ramp_to(sh->wheel_r, sh->wheel_l, cr, cl, sh->accel, sh->coupling);
    /* Down to the floor a column allows min(allowed, radius + floor): allowed is already the least of
     * the present distance and radius + clearance, and the floor is below the clearance. */
    double least = INFINITY, worst = 0.0, worst_floor = 0.0, floor_m = sh->radius + SHIELD_STATIC_FLOOR_M;
    int k0 = 0;
    for (int k = 0; k < sh->steps; ++k) {
        if (k == switch_k) {
            /* The wheels where the first ramp left them, ramping on to the second command. */
            double t_end = k * SHIELD_STEP_S;
            ramp = ramp_to(ramp_at(&ramp, 0, t_end), ramp_at(&ramp, 1, t_end), br, bl, sh->accel, sh->coupling);
            k0 = k;
        }
        double t_mid = (k - k0 + 0.5) * SHIELD_STEP_S;
        double wr = ramp_at(&ramp, 0, t_mid), wl = ramp_at(&ramp, 1, t_mid);
        double v = 0.5 * (wr + wl), om = (wr - wl) / sh->track;
        double mid = psi + 0.5 * SHIELD_STEP_S * om, px = x, py = y;
        x = x + SHIELD_STEP_S * v * cos(mid);
        y = y + SHIELD_STEP_S * v * sin(mid);
        psi = psi + SHIELD_STEP_S * om;
        double t = (k + 1.0) * SHIELD_STEP_S;
        for (Py_ssize_t q = 0; q < upto; ++q) {
            const double *d = sh->discs + 5 * q;
            double dx = x - (d[0] + d[2] * t), dy = y - (d[1] + d[3] * t);
            double gap = sqrt(dx * dx + dy * dy) - sh->radius - d[4];
            least = min2(least, gap + SHIELD_LATER_M_S * t);
            if (k == sh->steps - 1 && k > 0 && gap < sh->viable) {
                double ex = px - (d[0] + d[2] * (t - SHIELD_STEP_S)), ey = py - (d[1] + d[3] * (t - SHIELD_STEP_S));
                if (gap < sqrt(ex * ex + ey * ey) - sh->radius - d[4] - SHIELD_CLOSING_M)
                    least = min2(least, gap);
            }
        }
        /* The least gap only falls: a path that has come below give_up is done with. */
        if (least < give_up) {
            if (intrusion != NULL)
                *intrusion = INFINITY;
            if (near_floor != NULL)
                *near_floor = INFINITY;
            return least;
        }
        if (intrusion != NULL) {
            double mx = x - sh->p[0], my = y - sh->p[1];
            const World *w = sh->w;
            for (Py_ssize_t m = 0; m < sh->n_circles; ++m) {
                const double *ci = sh->circles + 4 * m;
                double d = len2d(x - ci[0], y - ci[1]) - ci[2];
                worst = max2(worst, ci[3] - d);
                worst_floor = max2(worst_floor, min2(ci[3], floor_m) - d);
            }
            for (Py_ssize_t m = 0; m < sh->n_statics; ++m) {
                double d = sh->dist[m] + (mx * sh->unit[2 * m] + my * sh->unit[2 * m + 1]);
                worst = max2(worst, sh->allowed[m] - d);
                worst_floor = max2(worst_floor, min2(sh->allowed[m], floor_m) - d);
            }
            double edge[4] = {x - w->wx0, y - w->wy0, w->wx1 - x, w->wy1 - y};
            for (int e = 0; e < 4; ++e) {
                worst = max2(worst, sh->edge_allowed[e] - edge[e]);
                worst_floor = max2(worst_floor, min2(sh->edge_allowed[e], floor_m) - edge[e]);
            }
        }
    }
    if (intrusion != NULL)
        *intrusion = floor(worst / SHIELD_TIE + 0.5);
    if (near_floor != NULL)
        *near_floor = floor(worst_floor / SHIELD_TIE + 0.5);
    return least;
}

static double shield_path(const Shield *sh, double cr, double cl, Py_ssize_t upto, double *intrusion,
                          double *near_floor)
{
    return shield_path2(sh, cr, cl, sh->steps, cr, cl, upto, intrusion, near_floor, -INFINITY);
}

/* An escape taken: its first pair to (vr, vl), its second pair and the time left on the first to plan. */
static void shield_take(double *vr, double *vl, double *plan, const double *first, const double *second, double left)
{
    *vr = first[0];
    *vl = first[1];
    plan[0] = second[0];
    plan[1] = second[1];
    plan[2] = left;
}

/* shield._escape: where no single pair keeps the discs out, a two-phase manoeuvre that does, its
 * first pair held for one of SHIELD_SWITCH_STEPS, then the second. Last tick's, while it stays good;
 * else the search goes on through SHIELD_ESCAPE_BLOCKS more (first pair, switch) blocks, in the order
 * of the first pairs (nearest the command first), then of the switch times, each with every second
 * pair in the same order; plan[3] counts the blocks searched. Without a good one, the manoeuvre that
 * keeps the discs farthest off: last tick's, or one of this tick's blocks that keeps them
 * SHIELD_HOLD_GAP_M farther off, if it keeps them that much farther off than the best single pair
 * (fallback_gap, on the grid of SHIELD_TIE). The first pair taken goes to (vr, vl), the rest to plan
 * (second pair, time left on the first); returns 1 if one was taken. plan[3] is 1 + the blocks searched
 * (0: no search under way); the blocks come out of budget. */
static int shield_escape(const Shield *sh, double *vr, double *vl, const double *cand, const int *order, int n_cand,
                         double least_intrusion, double margin, double fallback_gap, const double *previous,
                         double *plan, double dt, EscapeBudget *budget)
{
    static const int SWITCH_STEPS[] = SHIELD_SWITCH_STEPS;
    int n_switch = 0;
    while (n_switch < (int)(sizeof SWITCH_STEPS / sizeof SWITCH_STEPS[0]) && SWITCH_STEPS[n_switch] < sh->steps)
        ++n_switch;
    double intrusion, hold = SHIELD_HOLD_GAP_M / SHIELD_TIE;
    /* What a manoeuvre must keep the discs beyond to be taken, on the grid of SHIELD_TIE. */
    double beat = fallback_gap + hold;
    /* Last tick's manoeuvre where it keeps the discs farthest off so far (its second pair stays in plan). */
    int keep = 0;
    if (previous != NULL && plan[2] > 0.0) {
        int k = (int)lround(plan[2] / SHIELD_STEP_S);
        if (k > 0) {
            double gap = shield_path2(sh, previous[0], previous[1], k, plan[0], plan[1], sh->n_discs, &intrusion,
                                      NULL, -INFINITY);
            if (intrusion <= least_intrusion) {
                if (gap >= margin) {
                    *vr = previous[0];
                    *vl = previous[1];
                    plan[2] -= dt;
                    return 1;
                }
                double tied = floor(gap / SHIELD_TIE + 0.5);
                if (tied > beat) {
                    keep = 1;
                    beat = tied + hold;
                }
            }
        }
    }
    int blocks = n_cand * n_switch, from = (int)plan[3] - 1;
    if (from < 0 || from >= blocks)
        from = 0;
    int allowance = SHIELD_ESCAPE_BLOCKS;
    allowance = budget->share < allowance ? budget->share : allowance;
    allowance = budget->left < allowance ? budget->left : allowance;
    budget->left -= allowance;
    int to = from + allowance < blocks ? from + allowance : blocks;
    int failed_from = blocks; /* the first block of the present first pair whose first phase failed */
    /* The best of this tick's blocks: its gap on the grid, first pair, switch, second pair. */
    double found = -INFINITY;
    int found_a = -1, found_s = 0, found_b = 0;
    for (int j = from; j < to; ++j) {
        int a = j / n_switch, s = j % n_switch;
        const double *first = cand + 2 * order[a];
        if (s == 0 || j == from)
            failed_from = blocks;
        if (j >= failed_from)
            continue;
        /* Below this a manoeuvre can be neither good nor taken. */
        double floor_gap = min2(margin, max2(found, beat) * SHIELD_TIE);
        /* A first phase that already fails fails longer too. */
        Shield prefix = *sh;
        prefix.steps = SWITCH_STEPS[s];
        prefix.viable = -INFINITY; /* the path goes on past the prefix's end */
        double gap = shield_path2(&prefix, first[0], first[1], prefix.steps, first[0], first[1], sh->n_discs,
                                  &intrusion, NULL, floor_gap);
        if (gap < floor_gap || intrusion > least_intrusion) {
            failed_from = j;
            continue;
        }
        for (int b = 0; b < n_cand; ++b) {
            const double *second = cand + 2 * order[b];
            floor_gap = min2(margin, max2(found, beat) * SHIELD_TIE);
            gap = shield_path2(sh, first[0], first[1], SWITCH_STEPS[s], second[0], second[1], sh->n_discs, &intrusion,
                               NULL, floor_gap);
            if (intrusion > least_intrusion)
                continue;
            if (gap >= margin) {
                shield_take(vr, vl, plan, first, second, SWITCH_STEPS[s] * SHIELD_STEP_S - dt);
                plan[3] = 0.0;
                return 1;
            }
            double tied = floor(gap / SHIELD_TIE + 0.5);
            if (tied > found && tied > beat) {
                found = tied;
                found_a = a;
                found_s = s;
                found_b = b;
            }
        }
    }
    plan[3] = 1.0 + to;
    if (found_a >= 0) {
        shield_take(vr, vl, plan, cand + 2 * order[found_a], cand + 2 * order[found_b],
                    SWITCH_STEPS[found_s] * SHIELD_STEP_S - dt);
        return 1;
    }
    if (keep) {
        *vr = previous[0];
        *vl = previous[1];
        plan[2] -= dt;
        return 1;
    }
    plan[0] = plan[1] = plan[2] = 0.0;
    return 0;
}

/* Replaces (vr, vl), which would let a disc into the collision zone, by the nearest wheel pair of the
 * grid that keeps the discs out (shield.shield); returns 1. The pairs are tried nearest
 * first, so the usual case, a clear pair next to the command, costs a few predictions, not 82. */
static int shield_one(Shield *sh, double *vr, double *vl, double vmax, double amax, double margin, const double *previous,
                      double *plan, double dt, EscapeBudget *budget)
{
    enum { N_CAND = 1 + SHIELD_GRID * SHIELD_GRID };
    double cand[2 * N_CAND], gaps[N_CAND], key[N_CAND];
    double intrusion[N_CAND], near_floor[N_CAND];
    int order[N_CAND];
    cand[0] = *vr;
    cand[1] = *vl;
    for (int a = 0; a < SHIELD_GRID; ++a)
        for (int b = 0; b < SHIELD_GRID; ++b) {
            double *c = cand + 2 * (1 + a * SHIELD_GRID + b);
            c[0] = (-1.0 + a * (2.0 / (SHIELD_GRID - 1))) * vmax;
            c[1] = (-1.0 + b * (2.0 / (SHIELD_GRID - 1))) * vmax;
            shield_centrifugal(c, c + 1, sh->track, amax);
        }
    double vmax2 = vmax * vmax, change[N_CAND];
    for (int c = 0; c < N_CAND; ++c) {
        double dr = cand[2 * c] - *vr, dl = cand[2 * c + 1] - *vl;
        change[c] = 0.0;
        if (previous != NULL) {
            double er = cand[2 * c] - previous[0], el = cand[2 * c + 1] - previous[1];
            change[c] = (er * er + el * el) / vmax2;
        }
        /* On a grid of SHIELD_TIE: mirror-image pairs that differ only by rounding tie (shield._tie). */
        key[c] = floor(((dr * dr + dl * dl) / vmax2 + SHIELD_HOLD * change[c]) / SHIELD_TIE + 0.5);
        /* Insertion by (key, index): ties go to the first in the grid's order, as numpy's argmin. */
        int at = c;
        while (at > 0 && key[order[at - 1]] > key[c]) {
            order[at] = order[at - 1];
            --at;
        }
        order[at] = c;
    }
    int best = -1;
    for (int k = 0; k < N_CAND && best < 0; ++k) {
        int c = order[k];
        gaps[c] = shield_path(sh, cand[2 * c], cand[2 * c + 1], sh->n_discs, &intrusion[c], &near_floor[c]);
        if (intrusion[c] == 0.0 && gaps[c] >= margin)
            best = c;
    }
    if (best < 0) {
        /* Every pair was predicted: of those that close in least on a static obstacle (shield.shield),
         * the nearest clear one; without one, of those that close in least down to the floor, the one
         * that keeps the discs farthest off. */
        double least_intrusion = INFINITY, least_near_floor = INFINITY, best_key = INFINITY, best_gap = -INFINITY;
        int best_clear = -1, best_any = -1;
        for (int c = 0; c < N_CAND; ++c) {
            least_intrusion = min2(least_intrusion, intrusion[c]);
            least_near_floor = min2(least_near_floor, near_floor[c]);
        }
        for (int c = 0; c < N_CAND; ++c) {
            if (intrusion[c] <= least_intrusion && gaps[c] >= margin && key[c] < best_key) {
                best_key = key[c];
                best_clear = c;
            }
            if (near_floor[c] > least_near_floor)
                continue;
            double kept_off = floor((gaps[c] - SHIELD_HOLD_GAP_M * change[c]) / SHIELD_TIE + 0.5);
            if (kept_off > best_gap) {
                best_gap = kept_off;
                best_any = c;
            }
        }
        if (best_clear < 0 && shield_escape(sh, vr, vl, cand, order, N_CAND, least_intrusion, margin,
                                            floor(gaps[best_any] / SHIELD_TIE + 0.5), previous, plan, dt, budget))
            return 1;
        if (best_clear >= 0)
            memset(plan, 0, 4 * sizeof(double));
        best = best_clear >= 0 ? best_clear : best_any;
    } else {
        memset(plan, 0, 4 * sizeof(double));
    }
    if (best >= 0) {
        *vr = cand[2 * best];
        *vl = cand[2 * best + 1];
    }
    return 1;
}

/* Scratch for shield_robot: disc rows (the world's and every robot's), static columns. */
typedef struct {
    double *discs, *unit, *dist, *allowed, *circles;
} ShieldScratch;

/* Appends to the disc rows at nd the robots among the k nearby ones that are (fleeing = 1) or are
 * not (0) fleeing a disc, within range and able to come within the margin over the horizon; returns
 * the new count. */
static Py_ssize_t shield_add_robots(double *discs, Py_ssize_t nd, const Neighbours *nb, Py_ssize_t k, int fleeing,
                                    const double *p, double radius, double range, double horizon, double reach,
                                    double margin)
{
    for (Py_ssize_t a = 0; a < k; ++a) {
        Py_ssize_t jj = nb->near[a];
        double dx = nb->rx[jj] - p[0], dy = nb->ry[jj] - p[1];
        int flees = nb->fleeing != NULL && nb->fleeing[jj];
        if (flees != fleeing || dx * dx + dy * dy > range * range ||
            len2d(dx, dy) - radius - nb->rr[jj] - len2d(nb->rvx[jj], nb->rvy[jj]) * horizon - reach >= margin + 1e-6)
            continue;
        double *d = discs + 5 * nd++;
        d[0] = nb->rx[jj];
        d[1] = nb->ry[jj];
        d[2] = nb->rvx[jj];
        d[3] = nb->rvy[jj];
        d[4] = nb->rr[jj];
    }
    return nd;
}

/* Robot i's command (vr, vl) through the shield. Discs that cannot come within the margin over the
 * horizon, whatever the robot does, are left out (they change no choice; shield.shield considers them
 * all), and the static columns are gathered only once the command is found wanting. */
static int shield_robot(double *vr, double *vl, const double *previous, double *plan, const World *w, const Statics *st,
                        const Neighbours *nb, const double *par, const double *rp, const double *p, double psi,
                        double yaw_rate, int resting, const ShieldScratch *sc, EscapeBudget *budget)
{
    Py_ssize_t i = nb->i;
    double margin = par[P_DODGE_MARGIN], radius = 0.5 * rp[R_BODY], range = par[P_DODGE_RANGE];
    double speed = nb->rvx[i] * cos(psi) + nb->rvy[i] * sin(psi), spin = 0.5 * rp[R_TRACK] * yaw_rate;
    int steps = (int)lround(par[P_HORIZON] / SHIELD_STEP_S);
    steps = steps < 1 ? 1 : steps;
    double horizon = steps * SHIELD_STEP_S;
    double reach = max2(max2(rp[R_VMAX], max2(fabs(*vr), fabs(*vl))), max2(fabs(speed + spin), fabs(speed - spin))) * horizon;
    Py_ssize_t nd = 0;
    for (Py_ssize_t q = 0; q < w->n_moving; ++q) {
        /* Widened by as far as the disc moves in shield_turn_s (shield.shield). */
        const double *mo = w->moving + 5 * q;
        double disc_speed = len2d(mo[2], mo[3]), r_o = mo[4] + par[P_SHIELD_TURN] * disc_speed;
        double apart = len2d(mo[0] - p[0], mo[1] - p[1]) - radius - r_o;
        if (apart - disc_speed * horizon - reach < margin + 1e-6) {
            double *d = sc->discs + 5 * nd++;
            memcpy(d, mo, 4 * sizeof(double));
            d[4] = r_o;
        }
    }
    /* Robots the shield steers (fleeing a disc) do not keep clear: like the world's discs they make
     * it act (shield.shield). The others keep clear by their schemas and make it act only on a
     * predicted contact. Only the shield drives backwards, and it also watches the static obstacles
     * until the robot is no longer backing, or, at its goal or BLOCKED, no longer moving
     * (shield._BACKING_M_S). */
    int backing = speed < -SHIELD_BACKING_M_S || (resting && fabs(speed) > SHIELD_BACKING_M_S);
    Py_ssize_t k = grid_near(nb->g, nb->rx, nb->ry, p, i, nb->near);
    nd = shield_add_robots(sc->discs, nd, nb, k, 1, p, radius, range, horizon, reach, margin);
    /* shield.wheel_accelerations */
    double accel = rp[R_ACCEL], coupling = 0.0;
    if (par[P_TORQUE_RESPONSE] != 0.0) {
        wheel_coupling(rp, &accel, &coupling);
        accel *= rp[R_WHEEL] * rp[R_UMAX];
        coupling *= rp[R_WHEEL] * rp[R_UMAX];
    }
    Shield sh = {p, psi, speed + spin, speed - spin, radius, rp[R_TRACK], accel, coupling, steps, -INFINITY, sc->discs, nd,
                 sc->unit, sc->dist, sc->allowed, 0, sc->circles, 0, w, {0.0, 0.0, 0.0, 0.0}};
    int threat = nd > 0 && shield_path(&sh, *vr, *vl, nd, NULL, NULL) < margin;
    Py_ssize_t n_all = shield_add_robots(sc->discs, nd, nb, k, 0, p, radius, range, horizon, reach, margin);
    if (!threat && n_all > nd) {
        Shield others = sh;
        others.discs = sc->discs + 5 * nd;
        threat = shield_path(&others, *vr, *vl, n_all - nd, NULL, NULL) < SHIELD_ROBOT_CONTACT_M;
    }
    if (!threat && !backing)
        return 0;
    sh.n_discs = n_all;
    sh.viable = margin;
    /* The static columns as shield._intrusion takes them: the obstacles, the edge, the sensed discs; the
     * circles first, judged by their exact distance. A column the robot cannot come nearer than allowed
     * to, moving at most reach over the horizon, changes no choice and is left out. */
    static_surfaces(w, par, p, st->surf, st->dist, st->influence, st->object);
    Py_ssize_t M = n_static(w), columns = M + (Py_ssize_t)(st->sensed_to - st->sensed_from);
    Py_ssize_t exact = min2(w->n_circles, columns), kept = 0, kept_circles = 0;
    for (Py_ssize_t m = 0; m < columns; ++m) {
        double surface[2], d = column_surface(st, p, m, M, surface), allowed = min2(d, radius + SHIELD_STATIC_CLEARANCE_M);
        if (m < exact) {
            const double *ci = w->circles + 3 * m;
            if (len2d(p[0] - ci[0], p[1] - ci[1]) - ci[2] - reach > allowed + 1e-9)
                continue;
            double *row = sc->circles + 4 * kept_circles++;
            memcpy(row, ci, 3 * sizeof(double));
            row[3] = allowed;
            continue;
        }
        if (d - reach > allowed + 1e-9)
            continue;
        double ax = p[0] - surface[0], ay = p[1] - surface[1], norm = sqrt(ax * ax + ay * ay), flip = d < 0 ? -1.0 : 1.0;
        sc->unit[2 * kept] = flip * (norm > 0 ? ax / norm : ax);
        sc->unit[2 * kept + 1] = flip * (norm > 0 ? ay / norm : ay);
        sc->dist[kept] = d;
        sc->allowed[kept++] = allowed;
    }
    sh.n_statics = kept;
    sh.n_circles = kept_circles;
    double gaps_now[4] = {p[0] - w->wx0, p[1] - w->wy0, w->wx1 - p[0], w->wy1 - p[1]};
    for (int e = 0; e < 4; ++e)
        sh.edge_allowed[e] = min2(gaps_now[e], radius + SHIELD_STATIC_CLEARANCE_M);
    if (!threat) {
        double intrusion;
        shield_path(&sh, *vr, *vl, 0, &intrusion, NULL);
        if (intrusion == 0.0)
            return 0;
    }
    return shield_one(&sh, vr, vl, rp[R_VMAX], rp[R_AMAX], margin, previous, plan, par[P_DT], budget);
}

/* ---- Wheel-speed references for one robot: eq. (8), eqs. (9)-(10) ---- */

static void eq8(double rate, double vmax, double track, double *vr, double *vl)
{
    double half = 0.5 * track * rate;
    double inner_left = vmax * (vmax - half) / (vmax + fabs(half));
    double inner_right = vmax * (vmax + half) / (vmax + fabs(half));
    *vr = rate > 0 ? vmax : (rate < 0 ? inner_right : vmax);
    *vl = rate > 0 ? inner_left : vmax;
}

static double circumradius(const double *a, const double *c, const double *e)
{
    double area2 = fabs(a[0] * c[1] + c[0] * e[1] + e[0] * a[1] - a[1] * c[0] - c[1] * e[0] - e[1] * a[0]);
    double u = len2d(c[0] - a[0], c[1] - a[1]), v = len2d(e[0] - c[0], e[1] - c[1]), w = len2d(e[0] - a[0], e[1] - a[1]);
    return area2 > 1e-12 ? u * v * w / (2.0 * max2(area2, 1e-12)) : INFINITY;
}

static void centrifugal(double *vr, double *vl, const double *p_prev, const double *p_now, const double *dir, double dt,
                        double amax, int closed_form, double rate, double vmax)
{
    double vf = 0.5 * (*vr + *vl);
    if (closed_form) {
        double bound = sqrt(amax * vmax / max2(fabs(rate), 1e-300));
        double scale = vf > bound ? bound / (vf > 0 ? vf : 1.0) : 1.0;
        *vr *= scale;
        *vl *= scale;
        return;
    }
    for (int it = 0; it < 20; ++it) {
        double nxt[2] = {p_now[0] + vf * dt * dir[0], p_now[1] + vf * dt * dir[1]};
        double bound = sqrt(circumradius(p_prev, p_now, nxt) * amax);
        if (!(vf > bound + 1e-6))
            break;
        double scale = bound / (vf > 0 ? vf : 1.0);
        *vr *= scale;
        *vl *= scale;
        int settled = fabs(vf - bound) < 1e-4;
        vf = bound;
        if (settled)
            break;
    }
}

/* tracker.Tracker._dodge_at_rest: out of a moving disc's way (robots are not dodged at rest, so without
 * the world's moving discs there is nothing to do), pushed off whatever is near. */
static void dodge_at_rest(double *vr, double *vl, const World *w, const Statics *st, const Neighbours *nb,
                          const double *par, const double *rp, const double *p, const double *heading, const double *vel,
                          double margin, double vmax, double brake, double psi, double dt)
{
    Avoid acc = {0.0, 0.0, 0.0, INFINITY};
    Meeting meet = {p, heading, heading, vel, par, NULL, 0.5 * rp[R_BODY], vmax, margin, 0.0, 0, 1, &acc,
                    0.0, 0.0, INFINITY, INFINITY};
    meet_all(&meet, w->moving, w->n_moving, nb);
    if (isfinite(meet.soonest) && len2d(meet.dvx, meet.dvy) > 1e-6) {
        avoid_statics(&acc, w, st, par, p, margin, NULL, heading, 0.0);
        double ex = meet.dvx + acc.vx, ey = meet.dvy + acc.vy;
        if (len2d(ex, ey) > 1e-6) {
            double theta = wrap_pi(atan2(ey, ex) - psi);
            /* Backwards as well as forwards: no turn beyond 90 degrees. */
            int backwards = fabs(theta) > 0.5 * M_PI;
            if (backwards)
                theta = wrap_pi(theta + M_PI);
            double travel[2] = {backwards ? -heading[0] : heading[0], backwards ? -heading[1] : heading[1]};
            double speed = vmax;
            if (brake > 0) {
                /* Again, braking for what lies in the direction of travel. */
                Avoid ahead = {0.0, 0.0, 0.0, INFINITY};
                Meeting braking = {p, travel, heading, vel, par, NULL, 0.5 * rp[R_BODY], vmax, margin, brake, 0, 1,
                                   &ahead, 0.0, 0.0, INFINITY, INFINITY};
                avoid_statics(&ahead, w, st, par, p, margin, NULL, travel, brake);
                meet_all(&braking, w->moving, w->n_moving, nb);
                speed = clamp(ahead.stop, min2(par[P_CREEP], vmax), vmax);
            }
            double rate = fabs(theta) <= REST_STRAIGHT_RAD
                              ? 0.0
                              : theta / (par[P_HEADING_TIME] > 0 ? par[P_HEADING_TIME] : dt);
            eq8(rate, speed, rp[R_TRACK], vr, vl);
            centrifugal(vr, vl, p, p, travel, dt, rp[R_AMAX], 1, rate, speed);
            if (backwards) {
                double right = *vr;
                *vr = -*vl;
                *vl = -right;
            }
        }
    }
}

/* tracker.Tracker._back_off: how fast a BLOCKED robot backs away from the obstacles ahead of it (within
 * 60 degrees of its heading, nearer than blocked_standoff_m to its rim), braked for what lies behind. */
static double back_off(const World *w, const Statics *st, const Neighbours *nb, const double *par, const double *p,
                       const double *heading, double radius, double vmax, double margin, double brake)
{
    static_surfaces(w, par, p, st->surf, st->dist, st->influence, st->object);
    Py_ssize_t M = n_static(w), columns = M + (Py_ssize_t)(st->sensed_to - st->sensed_from);
    int near_ahead = 0;
    for (Py_ssize_t m = 0; m < columns && !near_ahead; ++m) {
        double surface[2], d = column_surface(st, p, m, M, surface);
        double tx = surface[0] - p[0], ty = surface[1] - p[1], norm = len2d(tx, ty);
        double ahead = norm > 0 ? (tx * heading[0] + ty * heading[1]) / norm : 0.0;
        near_ahead = ahead > BACK_OFF_COS && d - radius < par[P_BLOCKED_STANDOFF] && d > 0;
    }
    if (!near_ahead)
        return 0.0;
    double speed = min2(par[P_CREEP], vmax);
    if (brake > 0) {
        double back[2] = {-heading[0], -heading[1]};
        Avoid behind = {0.0, 0.0, 0.0, INFINITY};
        avoid_statics(&behind, w, st, par, p, margin, NULL, back, brake);
        /* And for the other robots: one beside it, backing off too, was backed into (seed 422). */
        Py_ssize_t k = grid_near(nb->g, nb->rx, nb->ry, p, nb->i, nb->near);
        for (Py_ssize_t a = 0; a < k; ++a) {
            Py_ssize_t jj = nb->near[a];
            double o[2] = {nb->rx[jj], nb->ry[jj]}, surface[2], d = moving_surface(o, nb->rr[jj], p, surface);
            avoid_one(&behind, p, surface, d, par[P_INFLUENCE], margin, 0.0, NULL, 0, back, brake);
        }
        speed = min2(speed, behind.stop);
    }
    return speed;
}

/* ---- Plant ---- */

typedef struct {
    double *x, *y, *psi, *v, *w, *pr, *pl;
} Plant;

static void derivatives(const double *y, double tr_in, double tl_in, const double *rp, double friction, double *out)
{
    double r = rp[R_WHEEL], half = 0.5 * rp[R_TRACK];
    double rate_r = (y[3] + y[4] * half) / r, rate_l = (y[3] - y[4] * half) / r;
    double tr = tr_in - friction * rate_r, tl = tl_in - friction * rate_l, mass, inertia;
    body_inertia(rp, &mass, &inertia);
    out[0] = y[3] * cos(y[2]);
    out[1] = y[3] * sin(y[2]);
    out[2] = y[4];
    out[3] = (tr + tl) / (r * mass);
    out[4] = half * (tr - tl) / (r * inertia);
    out[5] = rate_r;
    out[6] = rate_l;
}

static void dynamic_step(Plant *pl, Py_ssize_t i, double tau_r, double tau_l, const double *rp, const double *par)
{
    double y[7] = {pl->x[i], pl->y[i], pl->psi[i], pl->v[i], pl->w[i], pl->pr[i], pl->pl[i]};
    int sub = (int)par[P_SUBSTEPS];
    double h = par[P_DT] / sub, k1[7], k2[7], k3[7], k4[7], tmp[7];
    for (int s = 0; s < sub; ++s) {
        derivatives(y, tau_r, tau_l, rp, par[P_FRICTION], k1);
        for (int j = 0; j < 7; ++j)
            tmp[j] = y[j] + 0.5 * h * k1[j];
        derivatives(tmp, tau_r, tau_l, rp, par[P_FRICTION], k2);
        for (int j = 0; j < 7; ++j)
            tmp[j] = y[j] + 0.5 * h * k2[j];
        derivatives(tmp, tau_r, tau_l, rp, par[P_FRICTION], k3);
        for (int j = 0; j < 7; ++j)
            tmp[j] = y[j] + h * k3[j];
        derivatives(tmp, tau_r, tau_l, rp, par[P_FRICTION], k4);
        for (int j = 0; j < 7; ++j)
            y[j] = y[j] + (h / 6.0) * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
    }
    pl->x[i] = y[0], pl->y[i] = y[1], pl->psi[i] = y[2], pl->v[i] = y[3], pl->w[i] = y[4], pl->pr[i] = y[5], pl->pl[i] = y[6];
}

static void kinematic_step(Plant *pl, Py_ssize_t i, double vr, double vl, const double *rp, double dt)
{
    double v = 0.5 * (vr + vl), w = (vr - vl) / rp[R_TRACK], dpsi = w * dt;
    int small = fabs(dpsi) < 1e-9;
    double safe = small ? 1.0 : dpsi;
    double sinc = small ? 1.0 - dpsi * dpsi / 6.0 : sin(safe) / safe;
    double cosc = small ? dpsi / 2.0 : (1.0 - cos(safe)) / safe;
    double psi = pl->psi[i], dist = v * dt;
    pl->x[i] += dist * (cos(psi) * sinc - sin(psi) * cosc);
    pl->y[i] += dist * (sin(psi) * sinc + cos(psi) * cosc);
    pl->psi[i] = psi + dpsi;
    pl->v[i] = v;
    pl->w[i] = w;
    pl->pr[i] += vr * dt / rp[R_WHEEL];
    pl->pl[i] += vl * dt / rp[R_WHEEL];
}

/* PD on both wheels of robot i, then the speed governor (dynamics.pd_torques, speed_governor). */
static void pd(const Plant *pl, Py_ssize_t i, double vr, double vl, const double *rp, const double *par, double *ref_angle,
               double *prev_err, double *tau)
{
    double r = rp[R_WHEEL], half = 0.5 * rp[R_TRACK] * pl->w[i];
    double ref_rate[2] = {vr / r, vl / r};
    double angle[2] = {pl->pr[i], pl->pl[i]};
    double rate[2] = {(pl->v[i] + half) / r, (pl->v[i] - half) / r};
    double lag = par[P_MAX_LAG], umax = rp[R_UMAX], dt = par[P_DT];
    for (int j = 0; j < 2; ++j) {
        ref_angle[j] = clamp(ref_angle[j] + ref_rate[j] * dt, angle[j] - lag, angle[j] + lag);
        double err = ref_rate[j] - rate[j], raw;
        if (par[P_PD_VELOCITY] == 0.0)
            raw = par[P_KP] * (ref_angle[j] - angle[j]) + par[P_KD] * err;
        else
            raw = par[P_KP] * err + par[P_KD] * (err - prev_err[j]) / dt;
        tau[j] = clamp(raw, -umax, umax);
    }
    double a, b;
    wheel_coupling(rp, &a, &b);
    double ratio = b / a;
    double limit = rp[R_VMAX] / r, out[2];
    for (int j = 0; j < 2; ++j) {
        double hold = -ratio * tau[1 - j];
        double t = tau[j];
        if (rate[j] >= limit)
            t = min2(t, hold);
        else if (rate[j] <= -limit)
            t = max2(t, hold);
        out[j] = clamp(t, -umax, umax);
    }
    tau[0] = out[0];
    tau[1] = out[1];
    prev_err[0] = ref_rate[0] - rate[0];
    prev_err[1] = ref_rate[1] - rate[1];
}

/* ---- Buffers ---- */

static int get(PyObject *obj, Py_buffer *view, const char *what, char kind, Py_ssize_t count, int writable)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | PyBUF_ND | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0)
        return -1;
    int ok = view->format != NULL &&
             (kind == 'd' ? strcmp(view->format, "d") == 0 : (view->itemsize == 8 && strchr("lqn", view->format[0]) != NULL));
    if (!ok || (count >= 0 && view->len / view->itemsize != count)) {
        PyErr_Format(PyExc_ValueError, "step: %s must be a C-contiguous %s array of %zd items", what,
                     kind == 'd' ? "float64" : "int64", count);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

enum {
    B_X, B_Y, B_PSI, B_V, B_W, B_PR, B_PL, B_ROBOTS, B_TF, B_TI, B_SEGS, B_ORIG, B_SUFFIX, B_REF_ANGLE, B_PREV_ERR,
    B_CIRCLES, B_EDGES, B_GRID_NEAREST, B_GRID_DIST, B_GRID_META, B_MOVING, B_PARAMS, B_OUT, B_CONTACTS, B_SEEN,
    B_SENSED, B_SENSED_START, B_COUNT
};

/* step(x, y, psi, v, w, phi_r, phi_l, robots, tracker_f, tracker_i, segments, original, suffix, ref_angle,
 *      prev_rate_error, circles, edges, grid_nearest, grid_dist, grid_meta, moving, params, out, contacts,
 *      seen, sensed, sensed_start, capacity, n_polygons); seen (n, 2) are the positions the tracker is given
 *      (with any noise); robot i alone sees the discs sensed[sensed_start[i]:sensed_start[i + 1]] (x, y, r). */
static PyObject *py_step(PyObject *self, PyObject *args)
{
    PyObject *objs[B_COUNT];
    Py_ssize_t cap, n_polygons;
    if (!PyArg_ParseTuple(args, "OOOOOOOOOOOOOOOOOOOOOOOOOOOnn", &objs[0], &objs[1], &objs[2], &objs[3], &objs[4],
                          &objs[5], &objs[6], &objs[7], &objs[8], &objs[9], &objs[10], &objs[11], &objs[12], &objs[13],
                          &objs[14], &objs[15], &objs[16], &objs[17], &objs[18], &objs[19], &objs[20], &objs[21],
                          &objs[22], &objs[23], &objs[24], &objs[25], &objs[26], &cap, &n_polygons))
        return NULL;
    Py_buffer b[B_COUNT];
    int got = 0;
    PyObject *result = NULL;
    if (get(objs[B_X], &b[B_X], "x", 'd', -1, 1) < 0)
        return NULL;
    got = 1;
    Py_ssize_t n = b[B_X].len / 8;
    struct {
        const char *name;
        char kind;
        Py_ssize_t count;
        int writable;
    } spec[B_COUNT] = {
        {"x", 'd', n, 1}, {"y", 'd', n, 1}, {"heading", 'd', n, 1}, {"speed", 'd', n, 1}, {"yaw rate", 'd', n, 1},
        {"wheel right", 'd', n, 1}, {"wheel left", 'd', n, 1}, {"robots", 'd', n * R_COUNT, 0},
        {"tracker_f", 'd', n * F_COUNT, 1}, {"tracker_i", 'i', n * I_COUNT, 1}, {"segments", 'd', n * cap * 8, 1},
        {"original", 'd', n * cap * 8, 0}, {"suffix", 'd', n * (cap + 1), 0}, {"ref_angle", 'd', 2 * n, 1},
        {"prev_rate_error", 'd', 2 * n, 1}, {"circles", 'd', -1, 0}, {"edges", 'd', -1, 0},
        {"grid_nearest", 'd', -1, 0}, {"grid_dist", 'd', -1, 0}, {"grid_meta", 'd', 6, 0}, {"moving", 'd', -1, 0},
        {"params", 'd', P_COUNT, 0}, {"out", 'd', n * O_COUNT, 1}, {"contacts", 'd', n * C_COUNT, 1},
        {"seen", 'd', 2 * n, 0}, {"sensed", 'd', -1, 0}, {"sensed_start", 'i', n + 1, 0},
    };
    for (int i = 1; i < B_COUNT; ++i) {
        if (get(objs[i], &b[i], spec[i].name, spec[i].kind, spec[i].count, spec[i].writable) < 0)
            goto release;
        got = i + 1;
    }
    const double *par = b[B_PARAMS].buf;
    const double *meta = b[B_GRID_META].buf;
    World w = {
        .circles = b[B_CIRCLES].buf, .n_circles = b[B_CIRCLES].len / 8 / 3,
        .edges = b[B_EDGES].buf, .n_edges = b[B_EDGES].len / 8 / 5, .n_polygons = n_polygons,
        .grid_nearest = b[B_GRID_NEAREST].buf, .grid_dist = b[B_GRID_DIST].buf,
        .grid_rows = (Py_ssize_t)meta[0], .grid_cols = (Py_ssize_t)meta[1], .grid_res = meta[2],
        .grid_ox = meta[3], .grid_oy = meta[4], .has_grid = meta[5] != 0.0,
        .wx0 = par[P_WALL_X0], .wy0 = par[P_WALL_Y0], .wx1 = par[P_WALL_X1], .wy1 = par[P_WALL_Y1],
        .moving = b[B_MOVING].buf, .n_moving = b[B_MOVING].len / 8 / 5,
    };
    if (w.has_grid && (b[B_GRID_DIST].len / 8 != w.grid_rows * w.grid_cols * SECTORS ||
                       b[B_GRID_NEAREST].len / 8 != w.grid_rows * w.grid_cols * SECTORS * 2)) {
        PyErr_SetString(PyExc_ValueError, "step: grid arrays do not match grid_meta");
        goto release;
    }
    Plant pl = {b[B_X].buf, b[B_Y].buf, b[B_PSI].buf, b[B_V].buf, b[B_W].buf, b[B_PR].buf, b[B_PL].buf};
    const double *robots = b[B_ROBOTS].buf;
    double *tf = b[B_TF].buf, *segs = b[B_SEGS].buf, *out = b[B_OUT].buf, *contacts = b[B_CONTACTS].buf;
    int64_t *ti = b[B_TI].buf;
    const double *orig = b[B_ORIG].buf, *suffix = b[B_SUFFIX].buf;
    double *ref_angle = b[B_REF_ANGLE].buf, *prev_err = b[B_PREV_ERR].buf;
    const double *seen = b[B_SEEN].buf;
    const double *sensed = b[B_SENSED].buf;
    const int64_t *sensed_start = b[B_SENSED_START].buf;
    if (sensed_start[n] * 3 > b[B_SENSED].len / 8 || sensed_start[0] != 0) {
        PyErr_SetString(PyExc_ValueError, "step: sensed_start does not index sensed");
        goto release;
    }
    for (Py_ssize_t i = 0; i < n; ++i)
        if (sensed_start[i + 1] < sensed_start[i]) {
            PyErr_SetString(PyExc_ValueError, "step: sensed_start must not decrease");
            goto release;
        }
    Py_ssize_t M = n_static(&w);
    int64_t most_sensed = 0;
    for (Py_ssize_t i = 0; i < n; ++i)
        most_sensed = sensed_start[i + 1] - sensed_start[i] > most_sensed ? sensed_start[i + 1] - sensed_start[i] : most_sensed;
    Py_ssize_t shield_columns = M + (Py_ssize_t)most_sensed;
    double *work = PyMem_Malloc((size_t)(M * 4 + 4) * sizeof(double) + (size_t)(n + 1) * 5 * sizeof(double) +
                                (size_t)(5 * (w.n_moving + n) + 4 * shield_columns + 4 * w.n_circles + 4) * sizeof(double));
    int *object = PyMem_Malloc((size_t)(M + 1) * sizeof(int));
    Py_ssize_t *near = PyMem_Malloc((size_t)(n + 1) * sizeof(Py_ssize_t));
    unsigned char *fleeing = PyMem_Malloc((size_t)(n + 1));
    if (work == NULL || object == NULL || near == NULL || fleeing == NULL) {
        PyMem_Free(work);
        PyMem_Free(object);
        PyMem_Free(near);
        PyMem_Free(fleeing);
        PyErr_NoMemory();
        goto release;
    }
    double *surf = work, *dist = work + 2 * M, *influence = work + 3 * M;
    /* Robot positions and velocities before the plant moves: the discs every robot sees this tick. */
    double *rx = work + 4 * M + 4, *ry = rx + n + 1, *rvx = ry + n + 1, *rvy = rvx + n + 1, *rr = rvy + n + 1;
    double *shield_discs = rr + n + 1, *shield_unit = shield_discs + 5 * (w.n_moving + n) + 4;
    double *shield_dist = shield_unit + 2 * shield_columns;
    ShieldScratch scratch = {shield_discs, shield_unit, shield_dist, shield_dist + shield_columns,
                             shield_dist + 2 * shield_columns};
    double rmax = 0.0;
    int any_fleeing = 0, searching = 0;
    for (Py_ssize_t i = 0; i < n; ++i) {
        searching += ti[i * I_COUNT + I_STATUS] != ST_IDLE && tf[i * F_COUNT + F_PLAN_SEARCHED] > 0.0;
        rx[i] = pl.x[i];
        ry[i] = pl.y[i];
        rvx[i] = pl.v[i] * cos(pl.psi[i]);
        rvy[i] = pl.v[i] * sin(pl.psi[i]);
        rr[i] = 0.5 * robots[i * R_COUNT + R_BODY];
        rmax = max2(rmax, rr[i]);
        fleeing[i] = ti[i * I_COUNT + I_SHIELDING] != 0 && ti[i * I_COUNT + I_STATUS] != ST_IDLE;
        any_fleeing |= fleeing[i];
    }
    /* The robots that searched last tick share the fleet's escape blocks (shield.shield). */
    EscapeBudget budget = {SHIELD_FLEET_BLOCKS, SHIELD_FLEET_BLOCKS / (searching > 0 ? searching : 1)};
    budget.share = budget.share > 0 ? budget.share : 1;
    Grid g;
    double cell = max2(max2(par[P_DODGE_RANGE], par[P_INFLUENCE] + 2.0 * rmax), 1e-3);
    if (grid_build(&g, rx, ry, n, cell) < 0) {
        grid_free(&g);
        PyMem_Free(work);
        PyMem_Free(object);
        PyMem_Free(near);
        PyMem_Free(fleeing);
        PyErr_NoMemory();
        goto release;
    }

    /* A thread that gives up the GIL waits up to the switch interval to get it back while another
     * thread runs Python: for a small fleet that wait would be most of the tick, for a large one the
     * other threads gain a core. */
    PyThreadState *released = n >= RELEASE_GIL_ROBOTS ? PyEval_SaveThread() : NULL;
    double dt = par[P_DT];
    for (Py_ssize_t i = 0; i < n; ++i) {
        const double *rp = robots + i * R_COUNT;
        double *f = tf + i * F_COUNT;
        int64_t *iv = ti + i * I_COUNT;
        double *o = out + i * O_COUNT;
        double vr = 0.0, vl = 0.0;
        o[O_RESIDUAL] = 0.0;
        Neighbours nb = {&g, i, rx, ry, rvx, rvy, rr, any_fleeing ? fleeing : NULL, near};
        if (iv[I_STATUS] == ST_FOLLOWING || iv[I_STATUS] == ST_AVOIDING) {
            double p[2] = {seen[2 * i], seen[2 * i + 1]};
            double *rs = segs + i * cap * 8;
            const double *ro = orig + i * cap * 8;
            int64_t last = iv[I_NSEG] - 1;
            /* 1. Advance t (eq. 5). */
            double ds = par[P_DS_COMMANDED] != 0.0
                            ? f[F_COMMANDED]
                            : max2((p[0] - f[F_PREV_X]) * f[F_PREV_UX] + (p[1] - f[F_PREV_Y]) * f[F_PREV_UY], 0.0);
            int64_t k = iv[I_K];
            double t = f[F_T];
            int at_end = advance(rs, &k, &t, ds, last);
            int passed = 0;
            if (par[P_CATCH_UP] != 0.0) { /* tracker.TrackerParams.catch_up */
                const double *planned = ro + 8 * k;
                double caught = nearest_ahead(planned, t, p);
                if (k == last) {
                    double beyond = (p[0] - planned[6]) * (planned[6] - planned[4]) +
                                    (p[1] - planned[7]) * (planned[7] - planned[5]);
                    passed = caught >= 1.0 && beyond > 0;
                    if (par[P_PIN_GOAL] != 0.0)
                        caught = min2(caught, max2(t, PIN_LAST_T));
                }
                t = caught;
            }
            iv[I_K] = k;
            f[F_T] = t;
            f[F_PROGRESS] += ds;
            /* 2. Eq. (7), then the joint. */
            double *s = rs + 8 * k;
            double u = 1.0 - t, wts[4] = {u * u * u, 3.0 * t * u * u, 3.0 * t * t * u, t * t * t};
            int j = t <= 0.25 ? 0 : (t <= 0.5 ? 1 : (t <= 0.75 ? 2 : 3));
            if (j == 3 && k == last && par[P_PIN_GOAL] != 0.0)
                j = 2; /* the goal stays where it was drawn (tracker.TrackerParams.pin_goal) */
            double cur[2];
            for (int d = 0; d < 2; ++d)
                cur[d] = wts[0] * s[d] + wts[1] * s[2 + d] + wts[2] * s[4 + d] + wts[3] * s[6 + d];
            for (int d = 0; d < 2; ++d)
                s[2 * j + d] += (p[d] - cur[d]) / max2(wts[j], PIN_MIN_WEIGHT);
            double check[2];
            bz_eval(s, t, check);
            o[O_RESIDUAL] = len2d(check[0] - p[0], check[1] - p[1]);
            if (par[P_PROPAGATE] != 0.0 && k < last && j >= 2) {
                double *nx = s + 8;
                double handle = len2d(nx[2] - nx[0], nx[3] - nx[1]);
                double ox = s[6] - s[4], oy = s[7] - s[5], on = len2d(ox, oy);
                if (on > S_MIN_M) {
                    nx[0] = s[6];
                    nx[1] = s[7];
                    nx[2] = s[6] + handle * ox / on;
                    nx[3] = s[7] + handle * oy / on;
                }
            }
            /* 3. Direction vector and schemas. */
            double d1[2];
            bz_d1(s, t, d1);
            double sp = len2d(d1[0], d1[1]);
            if (sp < S_MIN_M) {
                bz_d2(s, t, d1);
                sp = len2d(d1[0], d1[1]);
            }
            double up[2] = {sp > 0 ? d1[0] / sp : d1[0], sp > 0 ? d1[1] / sp : d1[1]};
            double margin = par[P_SAFETY_MARGIN] < 0 ? 0.5 * rp[R_BODY] + 0.1 : par[P_SAFETY_MARGIN];
            double heading[2] = {cos(pl.psi[i]), sin(pl.psi[i])};
            double brake = par[P_OBSTACLE_BRAKE];
            int swirl = par[P_SWIRL] != 0.0;
            Avoid acc = {0.0, 0.0, 0.0, INFINITY};
            Statics st = {surf, dist, influence, object, sensed, sensed_start[i], sensed_start[i + 1]};
            avoid_statics(&acc, &w, &st, par, p, margin, swirl ? up : NULL, heading, brake);
            double vel[2] = {rvx[i], rvy[i]};
            Meeting meet = {p, heading, up, vel, par, swirl ? up : NULL, 0.5 * rp[R_BODY], rp[R_VMAX], margin, brake,
                            par[P_YIELD] != 0.0, 0, &acc, 0.0, 0.0, INFINITY, INFINITY};
            meet_all(&meet, w.moving, w.n_moving, &nb);
            double dvx = meet.dvx, dvy = meet.dvy, soonest = meet.soonest, yield_limit = meet.yield_limit;
            double cvx = par[P_PATH_GAIN] * up[0] + acc.vx + dvx, cvy = par[P_PATH_GAIN] * up[1] + acc.vy + dvy;
            double psi_d = len2d(cvx, cvy) > 1e-6 ? atan2(cvy, cvx) : f[F_HEADING_GOAL];
            double dir[2] = {cos(psi_d), sin(psi_d)};
            double vmax = rp[R_VMAX], limit = vmax;
            if (brake > 0)
                limit = clamp(acc.stop, min2(par[P_CREEP], vmax), vmax);
            limit = min2(limit, yield_limit);
            /* 4. Eq. (8), eqs. (9)-(10), goal slow-down. */
            double theta = wrap_pi(psi_d - pl.psi[i]);
            double rate = theta / (par[P_HEADING_TIME] > 0 ? par[P_HEADING_TIME] : dt);
            eq8(rate, limit, rp[R_TRACK], &vr, &vl);
            double prev[2] = {f[F_PREV_X], f[F_PREV_Y]};
            centrifugal(&vr, &vl, prev, p, dir, dt, rp[R_AMAX], par[P_CLOSED_FORM] != 0.0, rate, limit);
            if (par[P_GOAL_DECEL] > 0) {
                double left = partial_length(s, t, 1.0, 8) + suffix[i * (cap + 1) + k + 1];
                double cap_speed = max2(sqrt(2.0 * par[P_GOAL_DECEL] * max2(left, 0.0)), GOAL_CRAWL_M_S);
                double vf = 0.5 * (vr + vl);
                double scale = vf > cap_speed ? cap_speed / (vf > 0 ? vf : 1.0) : 1.0;
                vr *= scale;
                vl *= scale;
            }
            /* Status. */
            const double *goal = ro + 8 * last + 6;
            double to_goal = len2d(p[0] - goal[0], p[1] - goal[1]);
            int ended = at_end || (passed && to_goal <= par[P_GOAL_TOLERANCE]) ||
                        (k == last && to_goal < par[P_GOAL_RADIUS]);
            int reached = ended && to_goal <= par[P_GOAL_TOLERANCE];
            int yielding = isfinite(yield_limit);
            int avoiding = acc.strongest > 0 || isfinite(soonest) || yielding;
            iv[I_WINDOW_TICKS] += 1;
            int window_full = iv[I_WINDOW_TICKS] * dt >= par[P_BLOCKED_AFTER];
            const double *seg_end = ro + 8 * k + 6;
            double to_next = len2d(p[0] - seg_end[0], p[1] - seg_end[1]);
            double gained = k != iv[I_WINDOW_K] ? INFINITY : f[F_WINDOW_START] - to_next;
            int blocked = (ended && !reached) || (avoiding && window_full && gained < par[P_BLOCKED_PROGRESS]);
            /* Waiting for a crossing obstacle to pass is not being blocked. */
            if (window_full || yielding) {
                f[F_WINDOW_START] = to_next;
                iv[I_WINDOW_K] = k;
                iv[I_WINDOW_TICKS] = 0;
            }
            int status = reached ? ST_GOAL : (blocked ? ST_BLOCKED : (avoiding ? ST_AVOIDING : ST_FOLLOWING));
            if (status >= ST_BLOCKED)
                vr = vl = 0.0;
            iv[I_STATUS] = status;
            f[F_PREV_X] = p[0];
            f[F_PREV_Y] = p[1];
            f[F_PREV_UX] = up[0];
            f[F_PREV_UY] = up[1];
            f[F_HEADING_GOAL] = psi_d;
            f[F_COMMANDED] = 0.5 * (vr + vl) * dt;
        } else if (iv[I_STATUS] == ST_GOAL || iv[I_STATUS] == ST_BLOCKED) {
            double p[2] = {seen[2 * i], seen[2 * i + 1]};
            double heading[2] = {cos(pl.psi[i]), sin(pl.psi[i])}, vel[2] = {rvx[i], rvy[i]};
            double margin = par[P_SAFETY_MARGIN] < 0 ? 0.5 * rp[R_BODY] + 0.1 : par[P_SAFETY_MARGIN];
            double vmax = rp[R_VMAX], brake = par[P_OBSTACLE_BRAKE];
            Statics st = {surf, dist, influence, object, sensed, sensed_start[i], sensed_start[i + 1]};
            if (par[P_DODGE_AT_REST] != 0.0 && w.n_moving > 0)
                dodge_at_rest(&vr, &vl, &w, &st, &nb, par, rp, p, heading, vel, margin, vmax, brake, pl.psi[i], dt);
            if (iv[I_STATUS] == ST_BLOCKED && vr == 0.0 && vl == 0.0 && par[P_BLOCKED_STANDOFF] > 0.0)
                vr = vl = -back_off(&w, &st, &nb, par, p, heading, 0.5 * rp[R_BODY], vmax, margin, brake);
        }
        if (iv[I_STATUS] == ST_IDLE)
            iv[I_SHIELDING] = 0;
        if (par[P_SHIELD] != 0.0 && w.n_moving > 0 && iv[I_STATUS] != ST_IDLE) {
            double p[2] = {seen[2 * i], seen[2 * i + 1]};
            Statics st = {surf, dist, influence, object, sensed, sensed_start[i], sensed_start[i + 1]};
            int acted = shield_robot(&vr, &vl, iv[I_SHIELDING] ? f + F_SHIELD_R : NULL, f + F_PLAN_R, &w, &st, &nb, par, rp, p,
                                     pl.psi[i], pl.w[i], iv[I_STATUS] == ST_GOAL || iv[I_STATUS] == ST_BLOCKED,
                                     &scratch, &budget);
            iv[I_SHIELDING] = acted;
            if (!acted)
                memset(f + F_PLAN_R, 0, 4 * sizeof(double));
            f[F_SHIELD_R] = vr;
            f[F_SHIELD_L] = vl;
            /* A driving robot the shield steers is avoiding; one at rest keeps its status. */
            if (acted && iv[I_STATUS] == ST_FOLLOWING)
                iv[I_STATUS] = ST_AVOIDING;
            if (iv[I_STATUS] == ST_FOLLOWING || iv[I_STATUS] == ST_AVOIDING)
                f[F_COMMANDED] = 0.5 * (vr + vl) * dt;
        }
        o[O_VR] = vr;
        o[O_VL] = vl;
        /* The wheels and the plant (an external robot moves by itself: it is measured, not integrated). */
        if (par[P_EXTERNAL] != 0.0) {
            o[O_TAU_R] = o[O_TAU_L] = 0.0;
        } else if (par[P_KINEMATIC] != 0.0) {
            kinematic_step(&pl, i, vr, vl, rp, dt);
            o[O_TAU_R] = o[O_TAU_L] = 0.0;
        } else {
            double tau[2];
            pd(&pl, i, vr, vl, rp, par, ref_angle + 2 * i, prev_err + 2 * i, tau);
            dynamic_step(&pl, i, tau[0], tau[1], rp, par);
            o[O_TAU_R] = tau[0];
            o[O_TAU_L] = tau[1];
        }
    }
    /* Contacts at the new positions: the nearest of each kind (for events and the checks); other robots
     * count only within the neighbour range, cell. */
    grid_free(&g);
    int grid_ok = grid_build(&g, pl.x, pl.y, n, cell) == 0;
    for (Py_ssize_t i = 0; i < n && grid_ok; ++i) {
        double p[2] = {pl.x[i], pl.y[i]}, r_i = 0.5 * robots[i * R_COUNT + R_BODY];
        double *c = contacts + i * C_COUNT;
        static_surfaces(&w, par, p, surf, dist, influence, object);
        c[C_STATIC] = INFINITY;
        c[C_STATIC_INDEX] = -1;
        for (Py_ssize_t m = 0; m < M - 1; ++m)
            if (dist[m] - r_i < c[C_STATIC]) {
                c[C_STATIC] = dist[m] - r_i;
                c[C_STATIC_INDEX] = (double)m;
            }
        c[C_WALL] = dist[M - 1] - r_i;
        c[C_MOVING] = INFINITY;
        c[C_MOVING_INDEX] = -1;
        for (Py_ssize_t q = 0; q < w.n_moving; ++q) {
            const double *mo = w.moving + 5 * q;
            double gap = len2d(p[0] - mo[0], p[1] - mo[1]) - mo[4] - r_i;
            if (gap < c[C_MOVING]) {
                c[C_MOVING] = gap;
                c[C_MOVING_INDEX] = (double)q;
            }
        }
        c[C_ROBOT] = INFINITY;
        c[C_ROBOT_INDEX] = -1;
        Py_ssize_t k = grid_near(&g, pl.x, pl.y, p, i, near);
        for (Py_ssize_t a = 0; a < k; ++a) {
            Py_ssize_t jj = near[a];
            double centres = len2d(p[0] - pl.x[jj], p[1] - pl.y[jj]);
            double gap = centres - r_i - 0.5 * robots[jj * R_COUNT + R_BODY];
            if (centres <= cell && gap < c[C_ROBOT]) {
                c[C_ROBOT] = gap;
                c[C_ROBOT_INDEX] = (double)jj;
            }
        }
    }
    if (released != NULL)
        PyEval_RestoreThread(released);
    grid_free(&g);
    PyMem_Free(work);
    PyMem_Free(object);
    PyMem_Free(near);
    PyMem_Free(fleeing);
    result = Py_None;
    Py_INCREF(result);
release:
    for (int i = 0; i < got; ++i)
        PyBuffer_Release(&b[i]);
    return result;
}

static PyObject *py_param_names(PyObject *self, PyObject *noargs)
{
    PyObject *t = PyTuple_New(P_COUNT);
    if (t == NULL)
        return NULL;
    for (int i = 0; i < P_COUNT; ++i)
        PyTuple_SET_ITEM(t, i, PyUnicode_FromString(PARAM_NAMES[i]));
    return t;
}

/* segment_lengths(segments (K, 4, 2), out (K,)): arclength.segment_lengths in one call: sub-intervals
 * double per segment until two estimates agree to rtol (or max_sub is reached). */
static PyObject *py_segment_lengths(PyObject *self, PyObject *args)
{
    PyObject *so, *oo;
    double rtol;
    int sub0, max_sub;
    if (!PyArg_ParseTuple(args, "OOdii", &so, &oo, &rtol, &sub0, &max_sub))
        return NULL;
    Py_buffer sb, ob;
    if (get(so, &sb, "segments", 'd', -1, 0) < 0)
        return NULL;
    Py_ssize_t k = sb.len / 8 / 8;
    if (sb.len != k * 64 || get(oo, &ob, "out", 'd', k, 1) < 0) {
        if (sb.len == k * 64)
            PyBuffer_Release(&sb);
        else {
            PyBuffer_Release(&sb);
            PyErr_SetString(PyExc_ValueError, "segment_lengths: segments must be (K, 4, 2)");
        }
        return NULL;
    }
    const double *segs = sb.buf;
    double *out = ob.buf;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t i = 0; i < k; ++i) {
        int n = sub0;
        double length = partial_length(segs + 8 * i, 0.0, 1.0, n);
        while (n < max_sub) {
            n *= 2;
            double finer = partial_length(segs + 8 * i, 0.0, 1.0, n);
            int settled = fabs(finer - length) <= rtol * finer;
            length = finer;
            if (settled)
                break;
        }
        out[i] = length;
    }
    Py_END_ALLOW_THREADS
    PyBuffer_Release(&sb);
    PyBuffer_Release(&ob);
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"step", py_step, METH_VARARGS, "step(...): one tick of every robot, in place (see sim.Simulator)"},
    {"segment_lengths", py_segment_lengths, METH_VARARGS, "segment_lengths(segments, out, rtol, sub, max_sub)"},
    {"param_names", py_param_names, METH_NOARGS, "param_names() -> the names of the params vector, in order"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_tick", NULL, -1, methods};

PyMODINIT_FUNC PyInit__tick(void) { return PyModule_Create(&module); }
