/*
 * dqgravity.fast._core: the dynamics' Python boundary (dynamics.h), added to the module by
 * module.c's initialisation (dqg_add_dynamics).
 *
 * DynamicsPlan(plan, links, limits) is an immutable copy of a dynamics plan (n + 1,
 * DYNAMICS_COLUMNS) and its links (L, LINK_COLUMNS), checked once when made, with the
 * joint limits (2, n) or None. The calls take exact numpy.ndarray arguments of native
 * float64, C-contiguous and aligned, which the Python layer (dqgravity.fast.dynamics)
 * makes:
 *
 * - rnea(plan, q, qd, qdd, threads) and crba(plan, q, threads): the hot paths. With q (and
 *   qd, qdd) of one shape, (n,) or (N, n), within the plan's limits and finite, a new
 *   array of the efforts (..., n) or mass matrices (..., n, n); None for anything else
 *   (then the Python layer checks the arguments and raises, warns, or converts), so that
 *   a call costs no more than its arguments' checks here.
 * - dynamics(kind, plan, g0, q, qd, qdd, out, threads): the general call, gravity g0 (3,)
 *   in the base frame, into out; TypeError or ValueError for arguments that are not as
 *   said. Returns the NaN/inf count of the inputs.
 *
 * Batches of enough work release the GIL and run on up to threads threads (batch.c).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#define PY_ARRAY_UNIQUE_SYMBOL dqg_ARRAY_API
#define NO_IMPORT_ARRAY
#include <numpy/arrayobject.h>

#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "batch.h"
#include "boundary.h"
#include "dynamics.h"
#include "passes.h"

/* ------------------------------------------------------------------------------------ */
/* DynamicsPlan                                                                          */
/* ------------------------------------------------------------------------------------ */

typedef struct {
    PyObject_HEAD
    Py_ssize_t n;       /* joints */
    Py_ssize_t n_links; /* links */
    double *values;     /* (n + 1) * DQG_DYN_COLUMNS, row n holding g0 */
    double *links;      /* n_links * DQG_LINK_COLUMNS */
    double *limits;     /* NULL, or 2 n: lowest (n), then highest (n) */
} DynPlanObject;

static PyTypeObject DynPlanType;

static void dynplan_dealloc(DynPlanObject *self)
{
    dqg_free_object((PyObject *)self, self->values, self->links, self->limits);
}

static PyObject *dynplan_new(PyTypeObject *type, PyObject *args, PyObject *kwds)
{
    PyObject *plan_obj, *links_obj, *limits_obj;
    DynPlanObject *self;
    Py_ssize_t rows, n_links, two, bad;
    (void)type;
    if (kwds != NULL && PyDict_GET_SIZE(kwds) > 0) {
        PyErr_SetString(PyExc_TypeError, "DynamicsPlan() takes no keyword arguments");
        return NULL;
    }
    if (!PyArg_UnpackTuple(args, "DynamicsPlan", 3, 3, &plan_obj, &links_obj, &limits_obj))
        return NULL;
    self = PyObject_New(DynPlanObject, &DynPlanType);
    if (self == NULL)
        return NULL;
    self->values = self->links = self->limits = NULL;
    self->values = dqg_copy_matrix(plan_obj, "plan", -1, DQG_DYN_COLUMNS, &rows);
    if (self->values == NULL)
        goto fail;
    if (rows < 1) {
        PyErr_SetString(PyExc_ValueError, "plan must have n + 1 >= 1 rows");
        goto fail;
    }
    self->n = rows - 1;
    self->links = dqg_copy_matrix(links_obj, "links", -1, DQG_LINK_COLUMNS, &n_links);
    if (self->links == NULL)
        goto fail;
    self->n_links = n_links;
    if (limits_obj != Py_None) {
        self->limits = dqg_copy_matrix(limits_obj, "limits", 2, self->n, &two);
        if (self->limits == NULL)
            goto fail;
    }
    bad = dqg_dyn_plan_check(self->values, self->n, self->links, n_links);
    if (bad >= 0) {
        if (bad > self->n)
            PyErr_Format(PyExc_ValueError, "links row %zd: the joint must be -1 .. n - 1",
                         bad - n_links - 1);
        else
            PyErr_Format(PyExc_ValueError,
                         "plan row %zd: the parent must be -1 or an earlier row, the turn "
                         "and slide weights finite, the axis kind 0, 1, 2 (u = e_k) or 3, "
                         "and r_N (+-1, 0, 0, 0) where it is marked as not turning",
                         bad);
        goto fail;
    }
    return (PyObject *)self;
fail:
    Py_DECREF(self);
    return NULL;
}

static PyObject *dynplan_get_n(DynPlanObject *self, void *closure)
{
    (void)closure;
    return PyLong_FromSsize_t(self->n);
}

static PyObject *dynplan_get_n_links(DynPlanObject *self, void *closure)
{
    (void)closure;
    return PyLong_FromSsize_t(self->n_links);
}

static PyObject *dynplan_get_g0(DynPlanObject *self, void *closure)
{
    const double *g = self->values + self->n * DQG_DYN_COLUMNS;
    (void)closure;
    return Py_BuildValue("(ddd)", g[0], g[1], g[2]);
}

static PyGetSetDef dynplan_getset[] = {
    {"n", (getter)dynplan_get_n, NULL, PyDoc_STR("Joints."), NULL},
    {"n_links", (getter)dynplan_get_n_links, NULL, PyDoc_STR("Links."), NULL},
    {"g0", (getter)dynplan_get_g0, NULL, PyDoc_STR("Gravity in the base frame (row n)."), NULL},
    {NULL, NULL, NULL, NULL, NULL},
};

PyDoc_STRVAR(dynplan_doc,
             "DynamicsPlan(plan, links, limits)\n\n"
             "An immutable copy of a dynamics plan (n + 1, DYNAMICS_COLUMNS), g0 in its row\n"
             "n, and of its links (L, LINK_COLUMNS), checked once, here (ValueError for a\n"
             "bad parent, weight or link joint); limits (2, n), the lowest and highest joint\n"
             "positions, or None. rnea() and crba() return None for q outside them.");

static PyTypeObject DynPlanType = {
    DQG_TYPE_SLOTS("DynamicsPlan", DynPlanObject, dynplan),
    .tp_flags = Py_TPFLAGS_DEFAULT,
};

/* ------------------------------------------------------------------------------------ */
/* Arguments                                                                             */
/* ------------------------------------------------------------------------------------ */

/* Whether obj is exactly a numpy.ndarray of native float64, C-contiguous and aligned. */
static int is_plain_float64(PyObject *obj)
{
    PyArrayObject *a;
    if (!PyArray_CheckExact(obj))
        return 0;
    a = (PyArrayObject *)obj;
    return PyArray_TYPE(a) == NPY_DOUBLE && PyArray_ISNOTSWAPPED(a) &&
           PyArray_CHKFLAGS(a, NPY_ARRAY_C_CONTIGUOUS | NPY_ARRAY_ALIGNED);
}

/* Whether obj is a plain float64 array (is_plain_float64) of shape (n,) or (N, n). */
static int is_rows(PyObject *obj, Py_ssize_t n)
{
    int nd;
    if (!is_plain_float64(obj))
        return 0;
    nd = PyArray_NDIM((PyArrayObject *)obj);
    return (nd == 1 || nd == 2) && PyArray_DIMS((PyArrayObject *)obj)[nd - 1] == n;
}

/* Whether two arrays have one shape. */
static int same_dims(PyObject *a, PyObject *b)
{
    PyArrayObject *x = (PyArrayObject *)a, *y = (PyArrayObject *)b;
    return PyArray_NDIM(x) == PyArray_NDIM(y) &&
           PyArray_CompareLists(PyArray_DIMS(x), PyArray_DIMS(y), PyArray_NDIM(x));
}

static const double *data_of(PyObject *a)
{
    return (const double *)PyArray_DATA((PyArrayObject *)a);
}

/* The batch of a plan, run with the GIL released for enough work; with limits (the hot
 * paths), positions outside the plan's limits count as bad (tested by each thread). */
static Py_ssize_t run_rows(enum dqg_dyn_kind kind, const DynPlanObject *plan, const double *g0,
                           const double *q, const double *qd, const double *qdd, double *out,
                           Py_ssize_t rows, int threads, int limits)
{
    const double *lower = limits ? plan->limits : NULL;
    const double *upper = lower != NULL ? lower + plan->n : NULL;
    Py_ssize_t bad;
    if (rows * plan->n < DQG_RELEASE_GIL_MIN_WORK)
        return dqg_dynamics_rows_within(kind, plan->values, plan->n, plan->links, plan->n_links,
                                        g0, q, qd, qdd, out, rows, threads, lower, upper);
    Py_BEGIN_ALLOW_THREADS
    bad = dqg_dynamics_rows_within(kind, plan->values, plan->n, plan->links, plan->n_links, g0,
                                   q, qd, qdd, out, rows, threads, lower, upper);
    Py_END_ALLOW_THREADS
    return bad;
}

/* ------------------------------------------------------------------------------------ */
/* The hot paths                                                                         */
/* ------------------------------------------------------------------------------------ */

/* The result of a hot path: out if the count is 0, else None (NaN or infinity: the Python
 * layer names it) or MemoryError. */
static PyObject *hot_result(PyArrayObject *out, Py_ssize_t bad)
{
    if (bad == 0)
        return (PyObject *)out;
    Py_DECREF(out);
    if (bad == DQG_NO_MEMORY)
        return PyErr_NoMemory();
    Py_RETURN_NONE;
}

/* What a hot path reads from its arguments (hot_args). */
struct hot_call {
    const DynPlanObject *plan;
    int threads;
    Py_ssize_t rows; /* of the arrays: N, or 1 */
    PyObject *early; /* what the call returns if hot_args returns 0 */
};

/* The arguments of a hot path in args: (plan, the given count of arrays, threads). 1 with
 * the plan, the threads and the arrays' rows in *call; else 0 with call->early what the
 * call returns: None (a new reference) when an array is not a plain float64 array (n,) or
 * (N, n) of the first one's shape, NULL with TypeError (usage, the call's signature, in the
 * message) or ValueError for the threads. */
static int hot_args(PyObject *const *args, Py_ssize_t nargs, Py_ssize_t arrays,
                    const char *usage, struct hot_call *call)
{
    Py_ssize_t k;
    call->early = NULL;
    if (nargs != arrays + 2 || !Py_IS_TYPE(args[0], &DynPlanType)) {
        PyErr_Format(PyExc_TypeError, "%s: plan a DynamicsPlan", usage);
        return 0;
    }
    call->plan = (const DynPlanObject *)args[0];
    for (k = 1; k <= arrays; ++k) {
        if (!is_rows(args[k], call->plan->n) || (k > 1 && !same_dims(args[1], args[k]))) {
            Py_INCREF(Py_None);
            call->early = Py_None;
            return 0;
        }
    }
    call->threads = dqg_threads_of(args[arrays + 1]);
    call->rows = PyArray_NDIM((PyArrayObject *)args[1]) == 2
                     ? PyArray_DIMS((PyArrayObject *)args[1])[0]
                     : 1;
    return call->threads >= 0;
}

/* One configuration of a plan of at most DQG_DYN_STACK_JOINTS joints, straight to
 * dqg_rnea with scratch on the stack (what run_rows does for it, without the batch's
 * set-up): its positions' count outside the limits, or the NaN/inf count. */
static Py_ssize_t rnea_one(const DynPlanObject *plan, const double *q, const double *qd,
                           const double *qdd, double *out)
{
    double work[DQG_DYN_WORK_SIZE(DQG_DYN_STACK_JOINTS)];
    const Py_ssize_t n = plan->n;
    if (plan->limits != NULL) {
        const Py_ssize_t outside =
            dqg_count_outside(q, 1, n, plan->limits, plan->limits + n);
        if (outside > 0)
            return outside;
    }
    return dqg_rnea(plan->values, n, plan->values + n * DQG_DYN_COLUMNS, q, qd, qdd, out, work);
}

PyDoc_STRVAR(rnea_doc,
             "rnea(plan, q, qd, qdd, threads) -> ndarray or None\n\n"
             "Efforts (..., n) of a DynamicsPlan at q, qd, qdd, plain float64 arrays of one\n"
             "shape (n,) or (N, n), with the plan's gravity (row n); None for any other\n"
             "arguments, NaN or infinity, or q outside the plan's limits.");

static PyObject *core_rnea(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    struct hot_call c;
    PyArrayObject *out;
    (void)module;
    if (!hot_args(args, nargs, 3, "rnea(plan, q, qd, qdd, threads)", &c))
        return c.early;
    out = (PyArrayObject *)PyArray_SimpleNew(PyArray_NDIM((PyArrayObject *)args[1]),
                                             PyArray_DIMS((PyArrayObject *)args[1]), NPY_DOUBLE);
    if (out == NULL)
        return NULL;
    if (c.rows == 1 && c.plan->n <= DQG_DYN_STACK_JOINTS)
        return hot_result(out, rnea_one(c.plan, data_of(args[1]), data_of(args[2]),
                                        data_of(args[3]), (double *)PyArray_DATA(out)));
    return hot_result(out, run_rows(DQG_DYN_RNEA, c.plan,
                                    c.plan->values + c.plan->n * DQG_DYN_COLUMNS,
                                    data_of(args[1]), data_of(args[2]), data_of(args[3]),
                                    (double *)PyArray_DATA(out), c.rows, c.threads, 1));
}

PyDoc_STRVAR(crba_doc,
             "crba(plan, q, threads) -> ndarray or None\n\n"
             "Mass matrices (..., n, n) of a DynamicsPlan at q, a plain float64 array (n,) or\n"
             "(N, n); None for any other q, NaN or infinity, or q outside the limits.");

static PyObject *core_crba(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    struct hot_call c;
    PyArrayObject *out;
    npy_intp dims[3];
    int nd;
    (void)module;
    if (!hot_args(args, nargs, 1, "crba(plan, q, threads)", &c))
        return c.early;
    nd = PyArray_NDIM((PyArrayObject *)args[1]);
    dims[0] = c.rows;
    dims[nd - 1] = c.plan->n;
    dims[nd] = c.plan->n;
    out = (PyArrayObject *)PyArray_SimpleNew(nd + 1, dims, NPY_DOUBLE);
    if (out == NULL)
        return NULL;
    return hot_result(out, run_rows(DQG_DYN_CRBA, c.plan, NULL, data_of(args[1]), NULL, NULL,
                                    (double *)PyArray_DATA(out), c.rows, c.threads, 1));
}

/* ------------------------------------------------------------------------------------ */
/* The general call                                                                      */
/* ------------------------------------------------------------------------------------ */

/* obj a plain float64 array with the dims given (ndim of them), or TypeError/ValueError. */
static int check_array(PyObject *obj, const char *name, int ndim, const npy_intp *dims)
{
    if (!is_plain_float64(obj)) {
        PyErr_Format(PyExc_TypeError, "%s must be a C-contiguous aligned float64 ndarray", name);
        return -1;
    }
    if (PyArray_NDIM((PyArrayObject *)obj) != ndim ||
        !PyArray_CompareLists(PyArray_DIMS((PyArrayObject *)obj), dims, ndim)) {
        PyErr_Format(PyExc_ValueError, "%s has the wrong shape", name);
        return -1;
    }
    return 0;
}

/* Whether two arrays share any byte. */
static int arrays_overlap(PyObject *a, PyObject *b)
{
    const uintptr_t a0 = (uintptr_t)PyArray_DATA((PyArrayObject *)a);
    const uintptr_t b0 = (uintptr_t)PyArray_DATA((PyArrayObject *)b);
    const uintptr_t al = (uintptr_t)PyArray_NBYTES((PyArrayObject *)a);
    const uintptr_t bl = (uintptr_t)PyArray_NBYTES((PyArrayObject *)b);
    return al > 0 && bl > 0 && a0 < b0 + bl && b0 < a0 + al;
}

PyDoc_STRVAR(dynamics_doc,
             "dynamics(kind, plan, g0, q, qd, qdd, out, threads) -> int\n\n"
             "kind 0: efforts into out (N, n); 1: mass matrices into out (N, n, n) (qd, qdd\n"
             "unused); 2: regressors into out (N, n, 10 L). q, qd, qdd (N, n), g0 (3,), all\n"
             "C-contiguous aligned float64 ndarrays, out apart from every input. Returns\n"
             "how many entries of q, qd, qdd are NaN or infinite (out then meaningless).");

static PyObject *core_dynamics(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    static const char *const names[] = {"g0", "q", "qd", "qdd"};
    const DynPlanObject *plan;
    npy_intp dims[3];
    Py_ssize_t rows, bad;
    long kind;
    int threads, k;
    (void)module;
    if (nargs != 8 || !Py_IS_TYPE(args[1], &DynPlanType)) {
        PyErr_SetString(PyExc_TypeError,
                        "dynamics(kind, plan, g0, q, qd, qdd, out, threads): plan a DynamicsPlan");
        return NULL;
    }
    kind = PyLong_AsLong(args[0]);
    if (kind == -1 && PyErr_Occurred())
        return NULL;
    if (kind < 0 || kind > 2) {
        PyErr_Format(PyExc_ValueError, "kind must be 0, 1 or 2, got %ld", kind);
        return NULL;
    }
    plan = (const DynPlanObject *)args[1];
    threads = dqg_threads_of(args[7]);
    if (threads < 0)
        return NULL;
    if (!is_plain_float64(args[3]) || PyArray_NDIM((PyArrayObject *)args[3]) != 2) {
        PyErr_SetString(PyExc_TypeError, "q must be a C-contiguous float64 ndarray (N, n)");
        return NULL;
    }
    rows = PyArray_DIMS((PyArrayObject *)args[3])[0];
    dims[0] = 3;
    if (check_array(args[2], names[0], 1, dims) < 0)
        return NULL;
    dims[0] = rows;
    dims[1] = plan->n;
    for (k = 1; k < 4; ++k)
        if (check_array(args[2 + k], names[k], 2, dims) < 0)
            return NULL;
    dims[2] = kind == 1 ? plan->n : 10 * plan->n_links;
    if (check_array(args[6], "out", kind == 0 ? 2 : 3, dims) < 0)
        return NULL;
    if (!PyArray_ISWRITEABLE((PyArrayObject *)args[6])) {
        PyErr_SetString(PyExc_ValueError, "out is read-only");
        return NULL;
    }
    for (k = 2; k < 6; ++k) {
        if (arrays_overlap(args[6], args[k])) {
            PyErr_Format(PyExc_ValueError, "out overlaps %s", names[k - 2]);
            return NULL;
        }
    }
    bad = run_rows(kind == 0 ? DQG_DYN_RNEA : kind == 1 ? DQG_DYN_CRBA : DQG_DYN_REGRESSOR, plan,
                   data_of(args[2]), data_of(args[3]), data_of(args[4]), data_of(args[5]),
                   (double *)PyArray_DATA((PyArrayObject *)args[6]), rows, threads, 0);
    if (bad == DQG_NO_MEMORY)
        return PyErr_NoMemory();
    return PyLong_FromSsize_t(bad);
}

/* ------------------------------------------------------------------------------------ */
/* Registration                                                                          */
/* ------------------------------------------------------------------------------------ */

static PyMethodDef dynamics_methods[] = {
    {"rnea", (PyCFunction)(void (*)(void))core_rnea, METH_FASTCALL, rnea_doc},
    {"crba", (PyCFunction)(void (*)(void))core_crba, METH_FASTCALL, crba_doc},
    {"dynamics", (PyCFunction)(void (*)(void))core_dynamics, METH_FASTCALL, dynamics_doc},
    {NULL, NULL, 0, NULL},
};

/* The dynamics plan's columns as the C side reads them, for DYNAMICS_LAYOUT. */
static const struct dqg_column dyn_layout[] = {
    {"rn", DQG_DYN_RN, 4},           {"rnu", DQG_DYN_RNU, 4},
    {"tn", DQG_DYN_TN, 3},           {"ru", DQG_DYN_RU, 3},
    {"u", DQG_DYN_U, 3},             {"turn", DQG_DYN_TURN, 1},
    {"slide", DQG_DYN_SLIDE, 1},     {"parent", DQG_DYN_PARENT, 1},
    {"body", DQG_DYN_BODY, 4},       {"inertia", DQG_DYN_INERTIA, 6},
    {"armature", DQG_DYN_ARMATURE, 1},
    {"rn_matrix", DQG_DYN_RNM, 9},   {"axis_kind", DQG_DYN_KIND, 1},
    {"neutral_turns", DQG_DYN_NTURNS, 1},
};

/* A link row's columns, for LINK_LAYOUT. */
static const struct dqg_column link_layout[] = {
    {"r", DQG_LINK_R, 4},
    {"t", DQG_LINK_T, 3},
    {"joint", DQG_LINK_JOINT, 1},
};

/* Adds DynamicsPlan, the calls and the layouts to the module: 0, or -1 with an exception. */
int dqg_add_dynamics(PyObject *module)
{
    PyObject *layout;
    if (PyType_Ready(&DynPlanType) < 0)
        return -1;
    Py_INCREF(&DynPlanType);
    if (PyModule_AddObject(module, "DynamicsPlan", (PyObject *)&DynPlanType) < 0) {
        Py_DECREF(&DynPlanType);
        return -1;
    }
    if (PyModule_AddFunctions(module, dynamics_methods) < 0)
        return -1;
    if (PyModule_AddIntConstant(module, "DYNAMICS_COLUMNS", DQG_DYN_COLUMNS) < 0 ||
        PyModule_AddIntConstant(module, "LINK_COLUMNS", DQG_LINK_COLUMNS) < 0 ||
        PyModule_AddIntConstant(module, "DYNAMICS_PARALLEL_MIN_WORK",
                                DQG_DYN_PARALLEL_MIN_WORK) < 0)
        return -1;
    layout = dqg_layout_dict(dyn_layout, sizeof dyn_layout / sizeof dyn_layout[0]);
    if (layout == NULL || PyModule_AddObject(module, "DYNAMICS_LAYOUT", layout) < 0) {
        Py_XDECREF(layout);
        return -1;
    }
    layout = dqg_layout_dict(link_layout, sizeof link_layout / sizeof link_layout[0]);
    if (layout == NULL || PyModule_AddObject(module, "LINK_LAYOUT", layout) < 0) {
        Py_XDECREF(layout);
        return -1;
    }
    return 0;
}
