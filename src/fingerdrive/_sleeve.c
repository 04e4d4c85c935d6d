/*
 * The linear-tolerance ("sleeve") test of fingerdrive.waypoints, compiled.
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
 * distance, the chord direction must lie in each interior point's interval phi_j +- asin(eps/d_j).
 * The line and segment tests differ only when an interior point projects beyond the end; the angular
 * angular slack left inside the wedge bounds how far such a point can be from the end; where that bound
 * is not enough, the points that can project beyond the end are found by binary search on the running
 * maximum distance from the anchor, and only they are tested exactly. Near-ties fall back to the exact O(L) test.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>

#define WEDGE_MARGIN_RAD 1e-9 /* rounding in atan2/asin is ~1e-16 rad; keep fast decisions far from ties */
#define TIE_BAND 1e-9         /* relative band around eps in which a distance counts as a tie */
#define DEGENERATE_CHORD_M 1e-12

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

/* x is a difference of two atan2 results, so it lies in [-2 pi, 2 pi]. */
static double wrap_pi(double x)
{
    if (x > M_PI)
        return x - 2.0 * M_PI;
    if (x <= -M_PI)
        return x + 2.0 * M_PI;
    return x;
}

/* Wedge state of one anchor, carried between calls so that streaming resumes where it stopped. */
enum { HAVE_REF, TIE_SEEN, REF, LOW, HIGH, FARTHEST, STATE_SIZE };

static void reset_state(double *st)
{
    st[HAVE_REF] = 0.0;
    st[TIE_SEEN] = 0.0;
    st[REF] = 0.0;
    st[LOW] = -INFINITY;
    st[HIGH] = INFINITY;
    st[FARTHEST] = 0.0;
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

/* Inside the wedge with slack s, a point at least dist from the anchor lies within
 * eps cos(s) - sqrt(dist^2 - eps^2) sin(s) of the chord's line; one that projects beyond the end does so by
 * at most the overshoot. Both together bound its distance from the end by eps, with a margin. */
static int overshoot_within(double dist, double overshoot, double slack, double eps)
{
    if (dist <= eps || overshoot >= eps)
        return 0;
    double s = fmin(slack, 0.5 * M_PI);
    double lateral = eps * cos(s) - sqrt(dist * dist - eps * eps) * sin(s);
    return lateral <= sqrt(eps * eps - overshoot * overshoot) * (1.0 - TIE_BAND);
}

static int fails_from(const double *pts, Py_ssize_t a, Py_ssize_t j0, Py_ssize_t i, double eps)
{
    for (Py_ssize_t j = j0; j < i; ++j)
        if (segment_distance(pts + 2 * j, pts + 2 * a, pts + 2 * i) > eps)
            return 1;
    return 0;
}

/* Scan ends start..n-1 of the chord from anchor a; return the first that fails, or n.
 * st holds the wedge of the interior points a+1..start-1; farthest[] their running maximum distance. */
static Py_ssize_t scan(const double *pts, double *farthest, double *st, Py_ssize_t n, Py_ssize_t a,
                       Py_ssize_t start, double eps, int last_only)
{
    const double *pa = pts + 2 * a;
    if (last_only) {
        for (Py_ssize_t i = start > a + 2 ? start : a + 2; i < n; ++i)
            if (segment_distance(pts + 2 * (i - 1), pa, pts + 2 * i) > eps)
                return i;
        return n;
    }
    for (Py_ssize_t i = start; i < n; ++i) {
        double rx = pts[2 * i] - pa[0], ry = pts[2 * i + 1] - pa[1];
        double dist = sqrt(rx * rx + ry * ry);
        double raw = atan2(ry, rx);
        double phi = st[HAVE_REF] != 0.0 ? wrap_pi(raw - st[REF]) : raw;
        if (i >= a + 2) {
            double slack = fmin(phi - st[LOW], st[HIGH] - phi);
            int fails;
            if (st[TIE_SEEN] != 0.0)
                fails = fails_from(pts, a, a + 1, i, eps);
            else if (st[FARTHEST] <= eps) /* every interior point is within eps of the anchor */
                fails = 0;
            else if (dist > eps && slack <= -WEDGE_MARGIN_RAD)
                fails = 1;
            else if (slack < WEDGE_MARGIN_RAD)
                fails = fails_from(pts, a, a + 1, i, eps);
            else if (st[FARTHEST] <= dist) /* inside the wedge and nothing beyond the end */
                fails = 0;
            else if (overshoot_within(dist, st[FARTHEST] - dist, slack, eps))
                fails = 0;
            else /* only points beyond the end can still be too far */
                fails = fails_from(pts, a, first_beyond(farthest, a, i, dist), i, eps);
            if (fails)
                return i;
        }
        /* Point i is interior to every later chord. */
        if (fabs(dist - eps) <= TIE_BAND * eps) {
            st[TIE_SEEN] = 1.0;
        } else if (dist > eps) {
            if (st[HAVE_REF] == 0.0) {
                st[REF] = raw;
                phi = 0.0;
                st[HAVE_REF] = 1.0;
            }
            double half = asin(eps / dist);
            st[LOW] = fmax(st[LOW], phi - half);
            st[HIGH] = fmin(st[HIGH], phi + half);
        }
        st[FARTHEST] = fmax(st[FARTHEST], dist);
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

/* scan(points, farthest, state, anchor, start, eps, last_only) -> first failing end or len(points) */
static PyObject *py_scan(PyObject *self, PyObject *args)
{
    PyObject *pobj, *fobj, *sobj;
    Py_ssize_t anchor, start;
    double eps;
    int last_only;
    Py_buffer pv, fv, sv;
    if (!PyArg_ParseTuple(args, "OOOnndp", &pobj, &fobj, &sobj, &anchor, &start, &eps, &last_only))
        return NULL;
    if (get_buffer(pobj, &pv, 2, 0, "points") < 0)
        return NULL;
    if (get_buffer(fobj, &fv, 1, 1, "farthest") < 0) {
        PyBuffer_Release(&pv);
        return NULL;
    }
    if (get_buffer(sobj, &sv, 1, 1, "state") < 0) {
        PyBuffer_Release(&pv);
        PyBuffer_Release(&fv);
        return NULL;
    }
    Py_ssize_t n = pv.shape[0];
    PyObject *result = NULL;
    if (anchor < 0 || start <= anchor || start > n || fv.shape[0] < n || sv.shape[0] != STATE_SIZE)
        PyErr_SetString(PyExc_ValueError, "scan: anchor, start or buffer sizes out of range");
    else
        result = PyLong_FromSsize_t(
            scan((const double *)pv.buf, (double *)fv.buf, (double *)sv.buf, n, anchor, start, eps, last_only));
    PyBuffer_Release(&pv);
    PyBuffer_Release(&fv);
    PyBuffer_Release(&sv);
    return result;
}

static PyObject *py_significant_points(PyObject *self, PyObject *args)
{
    PyObject *obj;
    double eps;
    int last_only;
    Py_buffer view;
    if (!PyArg_ParseTuple(args, "Odp", &obj, &eps, &last_only))
        return NULL;
    if (get_buffer(obj, &view, 2, 0, "points") < 0)
        return NULL;
    const double *pts = (const double *)view.buf;
    Py_ssize_t n = view.shape[0];
    double *farthest = PyMem_Malloc((size_t)(n > 0 ? n : 1) * sizeof(double));
    PyObject *out = farthest == NULL ? PyErr_NoMemory() : PyList_New(0);
    if (out == NULL)
        goto fail;
    Py_ssize_t anchor = 0;
    double st[STATE_SIZE];
    for (;;) {
        PyObject *idx = PyLong_FromSsize_t(anchor);
        if (idx == NULL || PyList_Append(out, idx) < 0) {
            Py_XDECREF(idx);
            goto fail;
        }
        Py_DECREF(idx);
        if (anchor >= n - 1)
            break;
        Py_ssize_t f;
        reset_state(st);
        Py_BEGIN_ALLOW_THREADS
        f = scan(pts, farthest, st, n, anchor, anchor + 1, eps, last_only);
        Py_END_ALLOW_THREADS
        anchor = f >= n ? n - 1 : f - 1;
    }
    PyMem_Free(farthest);
    PyBuffer_Release(&view);
    return out;
fail:
    PyMem_Free(farthest);
    Py_XDECREF(out);
    PyBuffer_Release(&view);
    return NULL;
}

static PyObject *py_new_state(PyObject *self, PyObject *noargs)
{
    double st[STATE_SIZE];
    reset_state(st);
    return PyBytes_FromStringAndSize((const char *)st, sizeof st);
}

static PyMethodDef methods[] = {
    {"scan", py_scan, METH_VARARGS,
     "scan(points, farthest, state, anchor, start, eps, last_only) -> first failing end or len(points)"},
    {"significant_points", py_significant_points, METH_VARARGS,
     "significant_points(points, eps, last_only) -> list of waypoint indices"},
    {"new_state", py_new_state, METH_NOARGS, "new_state() -> bytes of the empty wedge state"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_sleeve", NULL, -1, methods};

PyMODINIT_FUNC PyInit__sleeve(void) { return PyModule_Create(&module); }
