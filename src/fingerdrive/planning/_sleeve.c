/*
 * The linear-tolerance ("sleeve") test of fingerdrive.planning.waypoints, compiled.
 *
 * The test is sequential by nature: each decision depends on the last waypoint (the anchor), so
 * vectorising over points does not help and a Python loop costs ~1 us per point. Here one point
 * costs a few tens of nanoseconds, which is what lets extraction keep up with Douglas-Peucker in
 * Rust (bench/). The batch function and the streaming extractor both run scan(), the streaming one
 * resuming from the state it left, so they decide every chord with the same instructions and emit
 * the same waypoints.
 *
 * Chord validity (spec section 3.2): every point strictly between the anchor a and the end i lies
 * within eps of the *segment* a-i. The Zhao-Saalfeld wedge decides most ends in O(1): for the line
 * distance, the chord direction must lie within asin(eps/d_j) of each interior point's direction. The
 * wedge is kept as its two boundary unit vectors and tested with cross products, so no trigonometric
 * function is evaluated. The line and segment tests differ only when an interior point projects
 * beyond the end; the angular slack left inside the wedge bounds how far such a point can be from the
 * end; where that bound is not enough, the points that can project beyond the end are found by binary
 * search on the running maximum distance from the anchor, and only they are tested exactly (whole
 * blocks at a time by their bounding boxes). Near-ties fall back to the exact test.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>

#define WEDGE_MARGIN 1e-9 /* sine of an angle; rounding is ~1e-16: keep fast decisions far from ties */
#define TIE_BAND 1e-9         /* relative band around eps in which a distance counts as a tie */
#define DEGENERATE_CHORD_M 1e-12

/* Inputs are finite (checked in Python), so plain comparisons do; fmin/fmax are library calls here. */
static inline double min2(double a, double b) { return a < b ? a : b; }
static inline double max2(double a, double b) { return a > b ? a : b; }

static double segment_distance(const double *p, const double *a, const double *b)
{
    double abx = b[0] - a[0], aby = b[1] - a[1];
    double apx = p[0] - a[0], apy = p[1] - a[1];
    double den = abx * abx + aby * aby;
    double lam = 0.0;
    if (den >= DEGENERATE_CHORD_M * DEGENERATE_CHORD_M) {
        lam = (apx * abx + apy * aby) / den;
        lam = lam < 0.0 ? 0.0 : (lam > 1.0 ? 1.0 : lam);
    }
    double dx = apx - lam * abx, dy = apy - lam * aby;
    return sqrt(dx * dx + dy * dy);
}

/* Wedge state of one anchor, carried between calls so that streaming resumes where it stopped.
 * HAVE_WEDGE: some interior point lies beyond eps; EMPTY: the wedge has closed; (LX, LY) and (HX, HY):
 * unit vectors of its clockwise and counter-clockwise boundaries, less than pi apart. */
enum { HAVE_WEDGE, EMPTY, TIE_SEEN, LX, LY, HX, HY, FARTHEST, STATE_SIZE };

static void reset_state(double *st)
{
    for (int k = 0; k < STATE_SIZE; ++k)
        st[k] = 0.0;
}

static inline double cross(double ax, double ay, double bx, double by) { return ax * by - ay * bx; }

/* Is unit vector v inside the wedge from l counter-clockwise to h (less than pi wide)? */
static inline int in_arc(double lx, double ly, double hx, double hy, double vx, double vy)
{
    return cross(lx, ly, vx, vy) >= 0.0 && cross(vx, vy, hx, hy) >= 0.0;
}

/* Intersect the wedge with the directions within asin(sh) of unit vector (ux, uy): the chords that pass
 * within eps of a point at distance eps/sh. Two arcs under pi wide meet in one arc that starts at one
 * of their starts and ends at one of their ends, or not at all. */
static void narrow_wedge(double *st, double ux, double uy, double sh)
{
    double ch = sqrt(1.0 - sh * sh);
    double tlx = ux * ch + uy * sh, tly = uy * ch - ux * sh; /* u turned clockwise by asin(sh) */
    double thx = ux * ch - uy * sh, thy = uy * ch + ux * sh; /* and counter-clockwise */
    if (st[HAVE_WEDGE] == 0.0) {
        st[HAVE_WEDGE] = 1.0;
        st[LX] = tlx, st[LY] = tly, st[HX] = thx, st[HY] = thy;
        return;
    }
    if (st[EMPTY] != 0.0)
        return;
    double lx = st[LX], ly = st[LY], hx = st[HX], hy = st[HY];
    int low_new = in_arc(lx, ly, hx, hy, tlx, tly), high_new = in_arc(lx, ly, hx, hy, thx, thy);
    int low_old = low_new || in_arc(tlx, tly, thx, thy, lx, ly);
    int high_old = high_new || in_arc(tlx, tly, thx, thy, hx, hy);
    if (!low_old || !high_old) {
        /* Closed, unless the arcs only just miss: then a later chord could still lie in a gap that
         * rounding hides, so the anchor's remaining chords are decided exactly. */
        if (fabs(cross(hx, hy, tlx, tly)) < WEDGE_MARGIN || fabs(cross(thx, thy, lx, ly)) < WEDGE_MARGIN)
            st[TIE_SEEN] = 1.0;
        st[EMPTY] = 1.0;
        return;
    }
    if (low_new)
        st[LX] = tlx, st[LY] = tly;
    if (high_new)
        st[HX] = thx, st[HY] = thy;
}

/* Points in [a+1, i) that may project beyond the end: the prefix maximum of their distance from the
 * anchor (farthest[j], non-decreasing in j) exceeds dist from the first such j on. */
static Py_ssize_t first_beyond(const double *farthest, Py_ssize_t a, Py_ssize_t i, double dist)
{
    Py_ssize_t lo = a + 1, hi = i;
    while (lo < hi) {
        Py_ssize_t mid = lo + (hi - lo) / 2;
        if (farthest[mid] > dist)
            hi = mid;
        else
            lo = mid + 1;
    }
    return lo;
}

/* Inside the wedge with angular slack s (sin_s = sin s, s < pi/2), a point at least dist from the
 * anchor lies within eps cos(s) - sqrt(dist^2 - eps^2) sin(s) of the chord's line; one that projects
 * beyond the end does so by at most the overshoot. Both together bound its distance from the end by
 * eps, with a margin. */
static int overshoot_within(double dist, double overshoot, double sin_s, double eps)
{
    if (dist <= eps || overshoot >= eps)
        return 0;
    double lateral = eps * sqrt(1.0 - sin_s * sin_s) - sqrt(dist * dist - eps * eps) * sin_s;
    return lateral <= sqrt(eps * eps - overshoot * overshoot) * (1.0 - TIE_BAND);
}

static int points_fail(const double *pts, Py_ssize_t a, Py_ssize_t j0, Py_ssize_t j1, Py_ssize_t i, double eps)
{
    for (Py_ssize_t j = j0; j < j1; ++j)
        if (segment_distance(pts + 2 * j, pts + 2 * a, pts + 2 * i) > eps)
            return 1;
    return 0;
}

/* Bounding boxes of consecutive blocks of BLOCK points, [min x, min y, max x, max y] each, filled as
 * scan() visits the points. The distance to a segment is convex, so its maximum over a box is at a
 * corner: a block whose four corners are within eps (less a rounding margin) holds no failing point. */
#define BLOCK 32
#define SMALL_STROKE 1024

static void box_add(double *boxes, const double *pts, Py_ssize_t i)
{
    double *b = boxes + 4 * (i / BLOCK);
    double x = pts[2 * i], y = pts[2 * i + 1];
    if (i % BLOCK == 0) { /* the first visit of a block's first point; revisits see only that point */
        b[0] = b[2] = x;
        b[1] = b[3] = y;
        return;
    }
    b[0] = min2(b[0], x);
    b[1] = min2(b[1], y);
    b[2] = max2(b[2], x);
    b[3] = max2(b[3], y);
}

static int box_within(const double *b, const double *pa, const double *pi, double eps)
{
    double bound = eps * (1.0 - TIE_BAND);
    double corner[4][2] = {{b[0], b[1]}, {b[2], b[1]}, {b[0], b[3]}, {b[2], b[3]}};
    for (int c = 0; c < 4; ++c)
        if (segment_distance(corner[c], pa, pi) > bound)
            return 0;
    return 1;
}

/* Does any point in [j0, i) lie farther than eps from the segment a-i? Every point before i has been
 * visited, so every block wholly inside the range has its box. */
static int fails_from(const double *pts, const double *boxes, Py_ssize_t a, Py_ssize_t j0, Py_ssize_t i,
                      double eps)
{
    Py_ssize_t first_block = (j0 + BLOCK - 1) / BLOCK, end_block = i / BLOCK;
    if (first_block >= end_block)
        return points_fail(pts, a, j0, i, i, eps);
    if (points_fail(pts, a, j0, first_block * BLOCK, i, eps))
        return 1;
    for (Py_ssize_t k = first_block; k < end_block; ++k)
        if (!box_within(boxes + 4 * k, pts + 2 * a, pts + 2 * i, eps) &&
            points_fail(pts, a, k * BLOCK, (k + 1) * BLOCK, i, eps))
            return 1;
    return points_fail(pts, a, end_block * BLOCK, i, i, eps);
}

/* Scan ends start..n-1 of the chord from anchor a; return the first that fails, or n.
 * st holds the wedge of the interior points a+1..start-1; farthest[] their running maximum distance;
 * boxes[] the block boxes of every point before start. */
static Py_ssize_t scan(const double *pts, double *farthest, double *boxes, double *st, Py_ssize_t n,
                       Py_ssize_t a, Py_ssize_t start, double eps, int last_only)
{
    const double *pa = pts + 2 * a;
    if (last_only) {
        for (Py_ssize_t i = start > a + 2 ? start : a + 2; i < n; ++i)
            if (segment_distance(pts + 2 * (i - 1), pa, pts + 2 * i) > eps)
                return i;
        return n;
    }
    for (Py_ssize_t i = start; i < n; ++i) {
        box_add(boxes, pts, i);
        double rx = pts[2 * i] - pa[0], ry = pts[2 * i + 1] - pa[1];
        double dist = sqrt(rx * rx + ry * ry);
        double inv = dist > 0.0 ? 1.0 / dist : 0.0; /* one division serves the direction and the sine */
        double ux = rx * inv, uy = ry * inv;
        if (i >= a + 2) {
            int fails;
            if (st[TIE_SEEN] != 0.0)
                fails = fails_from(pts, boxes, a, a + 1, i, eps);
            else if (st[FARTHEST] <= eps) /* every interior point is within eps of the anchor */
                fails = 0;
            else if (st[EMPTY] != 0.0 || dist == 0.0)
                fails = dist > eps ? 1 : fails_from(pts, boxes, a, a + 1, i, eps);
            else {
                /* The sine of the angle to the nearer boundary: the two angles sum to under pi. */
                double sin_s = min2(cross(st[LX], st[LY], ux, uy), cross(ux, uy, st[HX], st[HY]));
                if (dist > eps && sin_s <= -WEDGE_MARGIN)
                    fails = 1;
                else if (sin_s < WEDGE_MARGIN)
                    fails = fails_from(pts, boxes, a, a + 1, i, eps);
                else if (st[FARTHEST] <= dist) /* inside the wedge and nothing beyond the end */
                    fails = 0;
                else if (overshoot_within(dist, st[FARTHEST] - dist, sin_s, eps))
                    fails = 0;
                else /* only points beyond the end can still be too far */
                    fails = fails_from(pts, boxes, a, first_beyond(farthest, a, i, dist), i, eps);
            }
            if (fails)
                return i;
        }
        /* Point i is interior to every later chord. */
        if (fabs(dist - eps) <= TIE_BAND * eps)
            st[TIE_SEEN] = 1.0;
        else if (dist > eps)
            narrow_wedge(st, ux, uy, eps * inv);
        st[FARTHEST] = max2(st[FARTHEST], dist);
        farthest[i] = st[FARTHEST];
    }
    return n;
}

static int get_buffer(PyObject *obj, Py_buffer *view, int ndim, int writable, const char *what)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | PyBUF_ND | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0)
        return -1;
    if (view->ndim != ndim || (ndim == 2 && view->shape[1] != 2) || view->format == NULL ||
        strcmp(view->format, "d") != 0) {
        PyErr_Format(PyExc_ValueError, "%s must be a C-contiguous float64 array of the documented shape", what);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

static Py_ssize_t box_count(Py_ssize_t n) { return (n + BLOCK - 1) / BLOCK; }

/* scan(points, farthest, boxes, state, anchor, start, eps, last_only) -> first failing end or len(points) */
static PyObject *py_scan(PyObject *self, PyObject *args)
{
    PyObject *pobj, *fobj, *bobj, *sobj;
    Py_ssize_t anchor, start;
    double eps;
    int last_only;
    Py_buffer pv, fv, bv, sv;
    if (!PyArg_ParseTuple(args, "OOOOnndp", &pobj, &fobj, &bobj, &sobj, &anchor, &start, &eps, &last_only))
        return NULL;
    if (get_buffer(pobj, &pv, 2, 0, "points") < 0)
        return NULL;
    if (get_buffer(fobj, &fv, 1, 1, "farthest") < 0)
        goto release_p;
    if (get_buffer(bobj, &bv, 1, 1, "boxes") < 0)
        goto release_f;
    if (get_buffer(sobj, &sv, 1, 1, "state") < 0)
        goto release_b;
    Py_ssize_t n = pv.shape[0];
    PyObject *result = NULL;
    if (anchor < 0 || start <= anchor || start > n || fv.shape[0] < n || bv.shape[0] < 4 * box_count(n) ||
        sv.shape[0] != STATE_SIZE)
        PyErr_SetString(PyExc_ValueError, "scan: anchor, start or buffer sizes out of range");
    else
        result = PyLong_FromSsize_t(scan((const double *)pv.buf, (double *)fv.buf, (double *)bv.buf,
                                         (double *)sv.buf, n, anchor, start, eps, last_only));
    PyBuffer_Release(&sv);
    PyBuffer_Release(&bv);
    PyBuffer_Release(&fv);
    PyBuffer_Release(&pv);
    return result;
release_b:
    PyBuffer_Release(&bv);
release_f:
    PyBuffer_Release(&fv);
release_p:
    PyBuffer_Release(&pv);
    return NULL;
}

/* significant_points(points, eps, last_only, out) -> count; the waypoint indices go to out[:count].
 * Returns -1 - j instead if point j is not finite. */
static PyObject *py_significant_points(PyObject *self, PyObject *args)
{
    PyObject *obj, *oobj;
    double eps;
    int last_only;
    Py_buffer view, ov;
    if (!PyArg_ParseTuple(args, "OdpO", &obj, &eps, &last_only, &oobj))
        return NULL;
    if (get_buffer(obj, &view, 2, 0, "points") < 0)
        return NULL;
    if (PyObject_GetBuffer(oobj, &ov, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | PyBUF_ND | PyBUF_WRITABLE) < 0) {
        PyBuffer_Release(&view);
        return NULL;
    }
    const double *pts = (const double *)view.buf;
    Py_ssize_t n = view.shape[0];
    PyObject *result = NULL;
    double *farthest = NULL, *boxes = NULL;
    if (ov.ndim != 1 || ov.itemsize != sizeof(Py_ssize_t) || ov.format == NULL || ov.format[0] == 0 || strchr("lnq", ov.format[0]) == NULL ||
        ov.shape[0] < n || n < 1) {
        PyErr_SetString(PyExc_ValueError, "significant_points: out must be an intp array as long as points");
        goto done;
    }
    /* Short strokes, the common case, keep their scratch on the stack: an allocation costs as much as
     * scanning a hundred points. */
    double farthest_local[SMALL_STROKE], boxes_local[4 * ((SMALL_STROKE + BLOCK - 1) / BLOCK)];
    int local = n <= SMALL_STROKE;
    farthest = local ? farthest_local : PyMem_Malloc((size_t)n * sizeof(double));
    boxes = local ? boxes_local : PyMem_Malloc((size_t)(4 * box_count(n)) * sizeof(double));
    if (farthest == NULL || boxes == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    Py_ssize_t *out = (Py_ssize_t *)ov.buf, count = 0, anchor = 0;
    double st[STATE_SIZE];
    /* The finiteness check lives here, not in numpy, because a numpy reduction's fixed cost exceeds the
     * whole scan of a short stroke. */
    for (Py_ssize_t j = 0; j < n; ++j)
        if (!isfinite(pts[2 * j]) || !isfinite(pts[2 * j + 1])) {
            result = PyLong_FromSsize_t(-1 - j);
            goto done;
        }
    Py_BEGIN_ALLOW_THREADS
    for (;;) {
        out[count++] = anchor;
        if (anchor >= n - 1)
            break;
        reset_state(st);
        Py_ssize_t f = scan(pts, farthest, boxes, st, n, anchor, anchor + 1, eps, last_only);
        anchor = f >= n ? n - 1 : f - 1;
    }
    Py_END_ALLOW_THREADS
    result = PyLong_FromSsize_t(count);
done:
    if (farthest != farthest_local)
        PyMem_Free(farthest);
    if (boxes != boxes_local)
        PyMem_Free(boxes);
    PyBuffer_Release(&ov);
    PyBuffer_Release(&view);
    return result;
}

static PyObject *py_boxes_size(PyObject *self, PyObject *arg)
{
    Py_ssize_t n = PyLong_AsSsize_t(arg);
    if (n == -1 && PyErr_Occurred())
        return NULL;
    return PyLong_FromSsize_t(4 * box_count(n < 0 ? 0 : n));
}

static PyObject *py_new_state(PyObject *self, PyObject *noargs)
{
    double st[STATE_SIZE];
    reset_state(st);
    return PyBytes_FromStringAndSize((const char *)st, sizeof st);
}

static PyMethodDef methods[] = {
    {"scan", py_scan, METH_VARARGS,
     "scan(points, farthest, boxes, state, anchor, start, eps, last_only) -> first failing end or len(points)"},
    {"significant_points", py_significant_points, METH_VARARGS,
     "significant_points(points, eps, last_only, out) -> count written to out, or -1 - j if point j is not finite"},
    {"boxes_size", py_boxes_size, METH_O, "boxes_size(n) -> length of the boxes buffer for n points"},
    {"new_state", py_new_state, METH_NOARGS, "new_state() -> bytes of the empty wedge state"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_sleeve", NULL, -1, methods};

PyMODINIT_FUNC PyInit__sleeve(void) { return PyModule_Create(&module); }
