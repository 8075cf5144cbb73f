/*
 * dqgravity.fast._core: the compiled gravity passes as a CPython extension module.
 *
 * Arrays come in through the buffer protocol: float64 ("d", native byte order),
 * C-contiguous. The module's functions raise TypeError for an argument of the wrong type,
 * element type or layout, and ValueError for a wrong shape, a read-only output or an
 * output that overlaps an input; the Python layer turns these into the library's own
 * errors. The NumPy C API serves Kernel's call alone: it recognises plain numpy.ndarray
 * arguments directly (cheaper than the buffer protocol, which stays for every other
 * buffer) and, without out, allocates the efforts' array itself.
 *
 * An output may be its input itself (out is q: same memory, same shape), never a part of
 * it: every row's q is read before that row's efforts are written, in the single
 * configuration, the interleaved and the threaded passes alike.
 *
 * A plan is either a float64 buffer, whose parents and joint weights are checked (and which
 * is packed for the passes, dqg_pack) at every call, or a Plan: an immutable copy checked
 * and packed once, when it was made, and never again.
 *
 * Kernel is the control-loop callable: kernel(q, out) with the right arrays computes into
 * out and returns it with no more work than checking the two buffers, kernel(q) with the
 * right ndarray q into a new array; anything else is handed to the Python method
 * _general(q, out) of its subclass (_general(q, out, state) once a state is set).
 *
 * Alignment: the passes read and write doubles through double pointers, which C allows
 * only at addresses aligned for a double. A buffer at any other address (a NumPy view made
 * with np.frombuffer(b, offset=1), say) never reaches them: gravity() and passes() copy a
 * misaligned input into aligned memory and compute a misaligned output into aligned memory
 * copied out afterwards; a plan is copied before it is read; Kernel's call hands such
 * buffers to _general.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

/* Built against NumPy 2's headers, the module also runs with NumPy 1.x: the headers
 * target an older 1.x API by default (1.23 for NumPy 2.4's, see numpyconfig.h), which
 * the package's numpy>=1.24 satisfies. No API deprecated since NumPy 1.7 is used. */
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#define PY_ARRAY_UNIQUE_SYMBOL dqg_ARRAY_API /* shared with dynmodule.c */
#include <numpy/arrayobject.h>

#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "batch.h"
#include "boundary.h"
#include "passes.h"

/* Interned strings, created at module initialisation and never changed after. */
static PyObject *str_general;
static PyObject *str_q;
static PyObject *str_out;

/* The alignment of a double (offsetof of a double after a char: C99 has no _Alignof). */
struct dqg_align_probe {
    char c;
    double d;
};
#define DOUBLE_ALIGN offsetof(struct dqg_align_probe, d)

/* Whether p may be read or written as a double (or an array of them). */
static int is_aligned(const void *p)
{
    return (uintptr_t)p % DOUBLE_ALIGN == 0;
}

/* ------------------------------------------------------------------------------------ */
/* Buffers                                                                              */
/* ------------------------------------------------------------------------------------ */

/* Whether two buffers share any byte. Addresses are compared as integers: comparing
 * pointers into different objects is undefined in C. */
static int overlap(const Py_buffer *a, const Py_buffer *b)
{
    const uintptr_t a0 = (uintptr_t)a->buf;
    const uintptr_t b0 = (uintptr_t)b->buf;
    return a->len > 0 && b->len > 0 && a0 < b0 + (uintptr_t)b->len &&
           b0 < a0 + (uintptr_t)a->len;
}

/* Whether two buffers are the same memory (the shapes are compared separately). */
static int same_memory(const Py_buffer *a, const Py_buffer *b)
{
    return a->buf == b->buf && a->len == b->len;
}

static int same_shape(const Py_buffer *a, const Py_buffer *b)
{
    int k;
    if (a->ndim != b->ndim)
        return 0;
    for (k = 0; k < a->ndim; ++k)
        if (a->shape[k] != b->shape[k])
            return 0;
    return 1;
}

/* The joint count of a plan buffer of shape (n + 1, DQG_PLAN_COLUMNS), after checking the
 * shape (ValueError); -1 on error. */
static Py_ssize_t plan_shape_joints(const Py_buffer *plan)
{
    if (plan->ndim != 2 || plan->shape[0] < 1 || plan->shape[1] != DQG_PLAN_COLUMNS) {
        PyErr_Format(PyExc_ValueError, "plan must have shape (n + 1, %d)", DQG_PLAN_COLUMNS);
        return -1;
    }
    return plan->shape[0] - 1;
}

/* The joint count of a plan buffer (plan_shape_joints) after checking the parents and type
 * codes (ValueError) of its values, the buffer's own or an aligned copy of them; -1 on
 * error. */
static Py_ssize_t plan_joints(const Py_buffer *plan, const double *values)
{
    Py_ssize_t n, bad_row;
    n = plan_shape_joints(plan);
    if (n < 0)
        return -1;
    bad_row = dqg_plan_check(values, n);
    if (bad_row == n) {
        PyErr_Format(PyExc_ValueError, "plan has more than %ld joints", (long)DQG_MAX_JOINTS);
        return -1;
    }
    if (bad_row >= 0) {
        PyErr_Format(PyExc_ValueError,
                     "plan row %zd: the parent must be -1 or an earlier row and the turn "
                     "and slide weights finite",
                     bad_row);
        return -1;
    }
    return n;
}

/* Release the first k views of an array. */
static void release_all(Py_buffer *views, int k)
{
    while (k-- > 0)
        PyBuffer_Release(&views[k]);
}

/* The count of a pass, or MemoryError: a Python int or NULL. */
static PyObject *count_result(Py_ssize_t bad)
{
    if (bad == DQG_NO_MEMORY)
        return PyErr_NoMemory();
    return PyLong_FromSsize_t(bad);
}

/* ------------------------------------------------------------------------------------ */
/* Plan: an immutable, checked copy of a plan                                           */
/* ------------------------------------------------------------------------------------ */

typedef struct {
    PyObject_HEAD
    Py_ssize_t n;          /* joints */
    Py_ssize_t shape[2];   /* (n + 1, DQG_PLAN_COLUMNS) */
    Py_ssize_t strides[2]; /* in bytes */
    double *values;        /* (n + 1) * DQG_PLAN_COLUMNS, row n holding g0: the buffer */
    double *limits;        /* NULL, or 2 n: the lowest positions (n), then the highest (n) */
    dqg_plan packed;       /* what the passes read: values packed, in packed_memory */
    void *packed_memory;
} PlanObject;

static PyTypeObject PlanType;

static void plan_dealloc(PlanObject *self)
{
    dqg_free_object((PyObject *)self, self->packed_memory, self->limits, self->values);
}

/* Read-only buffer (n + 1, DQG_PLAN_COLUMNS) of float64, for inspection from Python. */
static int plan_getbuffer(PlanObject *self, Py_buffer *view, int flags)
{
    if (flags & PyBUF_WRITABLE) {
        PyErr_SetString(PyExc_BufferError, "a Plan is read-only");
        view->obj = NULL;
        return -1;
    }
    if ((flags & PyBUF_F_CONTIGUOUS) == PyBUF_F_CONTIGUOUS && self->shape[0] > 1) {
        PyErr_SetString(PyExc_BufferError, "a Plan is C-contiguous, not Fortran");
        view->obj = NULL;
        return -1;
    }
    view->buf = self->values;
    view->obj = (PyObject *)self;
    Py_INCREF(self);
    view->len = self->shape[0] * self->shape[1] * (Py_ssize_t)sizeof(double);
    view->readonly = 1;
    view->itemsize = sizeof(double);
    view->format = (flags & PyBUF_FORMAT) ? "d" : NULL;
    view->ndim = (flags & PyBUF_ND) == PyBUF_ND ? 2 : 1;
    view->shape = (flags & PyBUF_ND) == PyBUF_ND ? self->shape : NULL;
    view->strides = (flags & PyBUF_STRIDES) == PyBUF_STRIDES ? self->strides : NULL;
    view->suboffsets = NULL;
    view->internal = NULL;
    return 0;
}

/* A checked copy of a plan buffer, with a copy of limits unless that is NULL or None, or
 * obj itself (a new reference) if it is a Plan already and no limits are given; NULL with
 * an exception (TypeError or ValueError as for gravity()'s plan). The values are copied
 * (memcpy: any alignment) before they are read. */
static PlanObject *plan_copy(PyObject *obj, PyObject *limits)
{
    Py_buffer view;
    PlanObject *plan;
    Py_ssize_t n;
    if (limits == Py_None)
        limits = NULL;
    if (Py_IS_TYPE(obj, &PlanType) && limits == NULL) {
        Py_INCREF(obj);
        return (PlanObject *)obj;
    }
    if (dqg_get_float64(obj, &view, "plan", 0) < 0)
        return NULL;
    n = plan_shape_joints(&view);
    if (n < 0) {
        PyBuffer_Release(&view);
        return NULL;
    }
    plan = PyObject_New(PlanObject, &PlanType);
    if (plan == NULL) {
        PyBuffer_Release(&view);
        return NULL;
    }
    plan->n = n;
    plan->shape[0] = n + 1;
    plan->shape[1] = DQG_PLAN_COLUMNS;
    plan->strides[0] = DQG_PLAN_COLUMNS * (Py_ssize_t)sizeof(double);
    plan->strides[1] = sizeof(double);
    plan->limits = NULL;
    plan->values = (double *)PyMem_Malloc((size_t)view.len);
    plan->packed_memory = PyMem_Malloc(dqg_pack_size(n));
    if (plan->values == NULL || plan->packed_memory == NULL) {
        PyBuffer_Release(&view);
        Py_DECREF(plan);
        return (PlanObject *)PyErr_NoMemory();
    }
    memcpy(plan->values, view.buf, (size_t)view.len);
    n = plan_joints(&view, plan->values); /* the rows, read in the aligned copy */
    PyBuffer_Release(&view);
    if (n < 0) {
        Py_DECREF(plan);
        return NULL;
    }
    if (limits != NULL) {
        Py_ssize_t two;
        plan->limits = dqg_copy_matrix(limits, "limits", 2, n, &two);
        if (plan->limits == NULL) {
            Py_DECREF(plan);
            return NULL;
        }
    }
    dqg_pack(plan->values, n, plan->packed_memory, &plan->packed);
    if (plan->limits != NULL) {
        plan->packed.lower = plan->limits;
        plan->packed.upper = plan->limits + n;
    }
    return plan;
}

static PyObject *plan_new(PyTypeObject *type, PyObject *args, PyObject *kwds)
{
    const Py_ssize_t nargs = PyTuple_GET_SIZE(args);
    (void)type;
    if (nargs < 1 || nargs > 2 || (kwds != NULL && PyDict_GET_SIZE(kwds) > 0)) {
        PyErr_SetString(PyExc_TypeError, "Plan() takes one or two positional arguments");
        return NULL;
    }
    return (PyObject *)plan_copy(PyTuple_GET_ITEM(args, 0),
                                 nargs == 2 ? PyTuple_GET_ITEM(args, 1) : NULL);
}

static PyObject *plan_get_n(PlanObject *self, void *closure)
{
    (void)closure;
    return PyLong_FromSsize_t(self->n);
}

static PyObject *plan_get_has_limits(PlanObject *self, void *closure)
{
    (void)closure;
    return PyBool_FromLong(self->limits != NULL);
}

static PyGetSetDef plan_getset[] = {
    {"n", (getter)plan_get_n, NULL, PyDoc_STR("Joints: the plan has n + 1 rows."), NULL},
    {"has_limits", (getter)plan_get_has_limits, NULL,
     PyDoc_STR("Whether a Kernel call with this plan tests q against joint limits."), NULL},
    {NULL, NULL, NULL, NULL, NULL},
};

static PyBufferProcs plan_as_buffer = {(getbufferproc)plan_getbuffer, NULL};

PyDoc_STRVAR(plan_doc,
             "Plan(plan, limits=None)\n\n"
             "An immutable copy of a plan (n + 1, PLAN_COLUMNS), its parents and joint weights\n"
             "checked once, here (ValueError for a bad row, TypeError for a buffer that is\n"
             "not C-contiguous float64), and packed once for the passes; Plan(p) of a Plan p\n"
             "is p itself. gravity(), passes() and Kernel._set_plan take it without checking,\n"
             "copying or packing again. A read-only float64 buffer (n + 1, PLAN_COLUMNS):\n"
             "np.asarray(plan) shows the values as given. With limits, a float64 buffer\n"
             "(2, n) of the lowest and highest joint positions, a Kernel call hands any q\n"
             "with some q_i < lowest_i or q_i > highest_i to _general instead of computing\n"
             "(gravity() and passes() ignore the limits).");

static PyTypeObject PlanType = {
    DQG_TYPE_SLOTS("Plan", PlanObject, plan),
    .tp_as_buffer = &plan_as_buffer,
    .tp_flags = Py_TPFLAGS_DEFAULT,
};

/* The arguments that gravity() and passes() share: views of plan, g0, q, out and any
 * further outputs, where the passes read and write them (aligned), and the plan packed
 * for the passes. */
enum { ARG_PLAN, ARG_G0, ARG_Q, ARG_OUT, ARGS_MAX = 6 };

struct pass_args {
    Py_buffer v[ARGS_MAX];
    int held;                /* views held: v[0 .. held) */
    int count;               /* arguments: v[0 .. count) once all are held */
    double *data[ARGS_MAX];  /* v[k].buf, or an aligned copy of it if that is misaligned */
    void *copies[ARGS_MAX];  /* NULL, or the PyMem memory of data[k] */
    Py_ssize_t n;            /* joints */
    Py_ssize_t rows;         /* configurations */
    dqg_plan plan;           /* a Plan's own, or the plan buffer packed into small or memory */
    double small[512];       /* 4 KiB, enough for 16 joints */
    void *memory;            /* NULL, or PyMem memory for a bigger plan buffer */
};

static void pass_args_release(struct pass_args *a)
{
    int k;
    for (k = 0; k < ARGS_MAX; ++k) {
        PyMem_Free(a->copies[k]);
        a->copies[k] = NULL;
    }
    release_all(a->v, a->held);
    a->held = 0;
    PyMem_Free(a->memory);
    a->memory = NULL;
}

/* data[k] for view k: the buffer itself if aligned for doubles, else aligned PyMem memory
 * holding a copy of an input (k < ARG_OUT), or to be copied into an output once computed
 * (pass_args_finish); out that is q itself shares q's. 0, or -1 with MemoryError. */
static int pass_args_align(struct pass_args *a, int k)
{
    const Py_buffer *v = &a->v[k];
    if (is_aligned(v->buf)) {
        a->data[k] = (double *)v->buf;
        return 0;
    }
    if (k == ARG_OUT && same_memory(v, &a->v[ARG_Q])) {
        a->data[k] = a->data[ARG_Q]; /* computed in place in q's copy, then copied back */
        return 0;
    }
    a->copies[k] = PyMem_Malloc(v->len > 0 ? (size_t)v->len : 1);
    if (a->copies[k] == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    if (k < ARG_OUT)
        memcpy(a->copies[k], v->buf, (size_t)v->len);
    a->data[k] = (double *)a->copies[k];
    return 0;
}

/* Outputs computed into aligned memory, copied into their misaligned buffers. */
static void pass_args_finish(struct pass_args *a)
{
    int k;
    for (k = ARG_OUT; k < a->count; ++k)
        if (a->data[k] != a->v[k].buf)
            memcpy(a->v[k].buf, a->data[k], (size_t)a->v[k].len);
}

/* Views of args[0 .. count) (args[ARG_OUT] and any after it writable), named by names,
 * checked: the plan (a Plan as it was made, any other buffer here), g0 of shape (3,), q
 * (N, n), or (n,) too if single, out of q's shape, and no output overlapping another
 * argument unless out is q itself; each given aligned memory (pass_args_align); then the
 * plan packed (a Plan's once made). 0, or -1 with an exception and nothing held. */
static int pass_args_get(struct pass_args *a, PyObject *const *args, int count,
                         const char *const *names, int single)
{
    PlanObject *plan;
    Py_ssize_t n;
    int k, b;
    a->held = 0;
    a->count = count;
    a->memory = NULL;
    for (k = 0; k < ARGS_MAX; ++k) {
        a->data[k] = NULL;
        a->copies[k] = NULL;
    }
    for (k = 0; k < count; ++k) {
        if (dqg_get_float64(args[k], &a->v[k], names[k], k >= ARG_OUT) < 0)
            goto fail;
        a->held = k + 1;
    }
    plan = Py_IS_TYPE(args[ARG_PLAN], &PlanType) ? (PlanObject *)args[ARG_PLAN] : NULL;
    n = a->n = plan != NULL ? plan->n : plan_shape_joints(&a->v[ARG_PLAN]);
    if (n < 0)
        goto fail;
    if (a->v[ARG_G0].ndim != 1 || a->v[ARG_G0].shape[0] != 3) {
        PyErr_SetString(PyExc_ValueError, "g0 must have shape (3,)");
        goto fail;
    }
    if (!(((single && a->v[ARG_Q].ndim == 1) || a->v[ARG_Q].ndim == 2) &&
          a->v[ARG_Q].shape[a->v[ARG_Q].ndim - 1] == n)) {
        if (single)
            PyErr_Format(PyExc_ValueError, "q must have shape (%zd,) or (N, %zd)", n, n);
        else
            PyErr_Format(PyExc_ValueError, "q must have shape (N, %zd)", n);
        goto fail;
    }
    a->rows = a->v[ARG_Q].ndim == 2 ? a->v[ARG_Q].shape[0] : 1;
    if (!same_shape(&a->v[ARG_Q], &a->v[ARG_OUT])) {
        PyErr_SetString(PyExc_ValueError, "out must have the shape of q");
        goto fail;
    }
    for (k = ARG_OUT; k < count; ++k) {
        for (b = 0; b < k; ++b) {
            if (overlap(&a->v[k], &a->v[b]) &&
                !(k == ARG_OUT && b == ARG_Q && same_memory(&a->v[k], &a->v[b]))) {
                PyErr_Format(PyExc_ValueError, "%s overlaps %s (only out is q is allowed)",
                             names[k], names[b]);
                goto fail;
            }
        }
    }
    for (k = 0; k < count; ++k)
        if (pass_args_align(a, k) < 0)
            goto fail;
    if (plan != NULL) {
        a->plan = plan->packed;
        a->plan.lower = NULL; /* gravity() and passes() ignore a Plan's limits */
        a->plan.upper = NULL;
    } else {
        if (plan_joints(&a->v[ARG_PLAN], a->data[ARG_PLAN]) < 0)
            goto fail;
        if (dqg_pack_size(n) > sizeof a->small) {
            a->memory = PyMem_Malloc(dqg_pack_size(n));
            if (a->memory == NULL) {
                PyErr_NoMemory();
                goto fail;
            }
        }
        dqg_pack(a->data[ARG_PLAN], n, a->memory != NULL ? a->memory : (void *)a->small,
                 &a->plan);
    }
    return 0;

fail:
    pass_args_release(a);
    return -1;
}

/* ------------------------------------------------------------------------------------ */
/* Functions                                                                            */
/* ------------------------------------------------------------------------------------ */

PyDoc_STRVAR(gravity_doc,
             "gravity(plan, g0, q, out, threads) -> int\n\n"
             "Efforts at q (n,) or (N, n) into out (same shape; may be q itself) for the plan\n"
             "(n + 1, PLAN_COLUMNS) and gravity g0 (3,) in the base frame, on up to threads\n"
             "threads for a batch of at least PARALLEL_MIN_WORK joint evaluations. Returns\n"
             "how many entries of q are NaN or infinite. The plan is a Plan (checked when\n"
             "made) or a float64 array, checked at every call, which must not change during\n"
             "the call. A buffer at an address not aligned for a double is copied to aligned\n"
             "memory (an output computed there and copied into it).");

static PyObject *core_gravity(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    static const char *const names[] = {"plan", "g0", "q", "out"};
    struct pass_args a;
    Py_ssize_t bad;
    int threads;
    (void)module;

    if (nargs != 5) {
        PyErr_Format(PyExc_TypeError, "gravity() takes 5 arguments (%zd given)", nargs);
        return NULL;
    }
    threads = dqg_threads_of(args[4]);
    if (threads < 0)
        return NULL;
    if (pass_args_get(&a, args, 4, names, 1) < 0)
        return NULL;
    {
        const double *g0 = a.data[ARG_G0];
        const double *q = a.data[ARG_Q];
        double *out = a.data[ARG_OUT];
        const int one = a.v[ARG_Q].ndim == 1;
        if (a.rows * a.n < DQG_RELEASE_GIL_MIN_WORK) {
            bad = one ? dqg_gravity_one(&a.plan, g0, q, out)
                      : dqg_gravity_rows(&a.plan, g0, q, out, a.rows, threads);
        } else {
            Py_BEGIN_ALLOW_THREADS
            bad = one ? dqg_gravity_one(&a.plan, g0, q, out)
                      : dqg_gravity_rows(&a.plan, g0, q, out, a.rows, threads);
            Py_END_ALLOW_THREADS
        }
    }
    if (bad != DQG_NO_MEMORY)
        pass_args_finish(&a);
    pass_args_release(&a);
    return count_result(bad);
}

PyDoc_STRVAR(passes_doc,
             "passes(plan, g0, q, out, centroids, local_gravity) -> int\n\n"
             "Both passes for q (N, n): efforts into out (N, n) (may be q itself), the\n"
             "accumulated centroids A_i into centroids (N, n, 4) and g_i into local_gravity\n"
             "(N, n, 3). Returns how many entries of q are NaN or infinite. The plan is a\n"
             "Plan or a float64 array, as for gravity(); misaligned buffers as there.");

static PyObject *core_passes(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    enum { CENTROIDS = ARG_OUT + 1, GRAVITY, VIEWS };
    static const char *const names[VIEWS] = {"plan", "g0", "q", "out", "centroids",
                                             "local_gravity"};
    struct pass_args a;
    Py_ssize_t n, rows, bad;
    (void)module;

    if (nargs != VIEWS) {
        PyErr_Format(PyExc_TypeError, "passes() takes %d arguments (%zd given)", VIEWS, nargs);
        return NULL;
    }
    if (pass_args_get(&a, args, VIEWS, names, 0) < 0)
        return NULL;
    n = a.n;
    rows = a.rows;
    if (a.v[CENTROIDS].ndim != 3 || a.v[CENTROIDS].shape[0] != rows ||
        a.v[CENTROIDS].shape[1] != n || a.v[CENTROIDS].shape[2] != 4) {
        PyErr_Format(PyExc_ValueError, "centroids must have shape (%zd, %zd, 4)", rows, n);
        pass_args_release(&a);
        return NULL;
    }
    if (a.v[GRAVITY].ndim != 3 || a.v[GRAVITY].shape[0] != rows ||
        a.v[GRAVITY].shape[1] != n || a.v[GRAVITY].shape[2] != 3) {
        PyErr_Format(PyExc_ValueError, "local_gravity must have shape (%zd, %zd, 3)", rows, n);
        pass_args_release(&a);
        return NULL;
    }
    {
        const double *g0 = a.data[ARG_G0];
        const double *q = a.data[ARG_Q];
        double *out = a.data[ARG_OUT];
        double *centroids = a.data[CENTROIDS];
        double *gravity = a.data[GRAVITY];
        if (rows * n < DQG_RELEASE_GIL_MIN_WORK) {
            bad = dqg_passes_rows(&a.plan, g0, q, out, centroids, gravity, rows);
        } else {
            Py_BEGIN_ALLOW_THREADS
            bad = dqg_passes_rows(&a.plan, g0, q, out, centroids, gravity, rows);
            Py_END_ALLOW_THREADS
        }
    }
    if (bad != DQG_NO_MEMORY)
        pass_args_finish(&a);
    pass_args_release(&a);
    return count_result(bad);
}

PyDoc_STRVAR(sincos_doc, "sincos(x) -> (sin x, cos x), as the passes compute them.");

static PyObject *core_sincos(PyObject *module, PyObject *arg)
{
    double x, s, c;
    (void)module;
    x = PyFloat_AsDouble(arg);
    if (x == -1.0 && PyErr_Occurred())
        return NULL;
    dqg_sincos(x, &s, &c);
    return Py_BuildValue("(dd)", s, c);
}

PyDoc_STRVAR(simd_target_doc,
             "simd_target() -> str\n\n"
             "The instruction set of the interleaved passes on this processor: 'avx512f',\n"
             "'avx2' or 'default' where several versions were compiled, else 'none'.");

static PyObject *core_simd_target(PyObject *module, PyObject *unused)
{
    (void)module;
    (void)unused;
    return PyUnicode_FromString(dqg_simd_target());
}

/* ------------------------------------------------------------------------------------ */
/* Kernel                                                                               */
/* ------------------------------------------------------------------------------------ */

static PyTypeObject KernelType;

typedef struct {
    PyObject_HEAD
    vectorcallfunc vectorcall;
    /* The plan and the state (any object a subclass keeps with it, or NULL) are replaced
     * together, never changed in place: a call reads both once, at its start. */
    PlanObject *plan; /* NULL until _set_plan */
    PyObject *state;
    int threads;
    PyObject *weakrefs;
} KernelObject;

/* self._general(q, out), or self._general(q, out, state) with the state the call started
 * with, called as Python calls a method: found on the instance's type (a subclass's
 * definition), bound to the instance. */
static PyObject *kernel_general(KernelObject *self, PyObject *state, PyObject *q, PyObject *out)
{
    PyObject *stack[5] = {NULL, (PyObject *)self, q, out, state};
    const size_t nargs = state != NULL ? 4 : 3;
    return PyObject_VectorcallMethod(str_general, stack + 1,
                                     nargs | PY_VECTORCALL_ARGUMENTS_OFFSET, NULL);
}

/* The efforts of rows configurations q (a single one if one) into out with plan, with the
 * GIL released for enough work. Returns the NaN/inf count of q, or, for a plan with
 * limits, a positive count too if some q_i is outside them (out is then incomplete:
 * batch.h), or DQG_NO_MEMORY. The caller holds plan, q and out (by a reference or a
 * buffer view). */
static Py_ssize_t kernel_compute(const KernelObject *self, const PlanObject *plan,
                                 const double *q, double *out, Py_ssize_t rows, int one)
{
    const Py_ssize_t n = plan->n;
    const double *g0 = plan->values + n * DQG_PLAN_COLUMNS;
    const int threads = self->threads;
    dqg_plan packed = plan->packed; /* with the limits: tested block by block */
    Py_ssize_t bad = 0;
    /* the GIL released for enough work (Py_BEGIN_ALLOW_THREADS, written out) */
    PyThreadState *saved = rows * n >= DQG_RELEASE_GIL_MIN_WORK ? PyEval_SaveThread() : NULL;
    if (packed.lower != NULL && q == out) {
        /* in place: every row tested before any is overwritten */
        bad = dqg_count_outside(q, rows, n, packed.lower, packed.upper);
        packed.lower = packed.upper = NULL;
    }
    if (bad == 0)
        bad = one ? dqg_gravity_one(&packed, g0, q, out)
                  : dqg_gravity_rows(&packed, g0, q, out, rows, threads);
    if (saved != NULL)
        PyEval_RestoreThread(saved);
    return bad;
}

/* Whether obj is exactly a numpy.ndarray of native float64, C-contiguous and aligned, of
 * shape (n,) or (N, n): what the call reads directly, without the buffer protocol (which
 * costs a few tens of nanoseconds per array, as much as a UR5's joint or two). */
static int is_direct_array(PyObject *obj, Py_ssize_t n)
{
    PyArrayObject *a;
    int nd;
    if (!PyArray_CheckExact(obj))
        return 0;
    a = (PyArrayObject *)obj;
    nd = PyArray_NDIM(a);
    return (nd == 1 || nd == 2) && PyArray_DIMS(a)[nd - 1] == n &&
           PyArray_TYPE(a) == NPY_DOUBLE && PyArray_ISNOTSWAPPED(a) &&
           PyArray_CHKFLAGS(a, NPY_ARRAY_C_CONTIGUOUS | NPY_ARRAY_ALIGNED) &&
           is_aligned(PyArray_DATA(a));
}

/* Whether obj is an ndarray subclass with a mask (numpy.ma.MaskedArray and its kind). */
static int is_masked(PyObject *obj)
{
    int has;
    if (!PyArray_Check(obj) || PyArray_CheckExact(obj))
        return 0;
    has = PyObject_HasAttrString(obj, "_mask");
    return has > 0;
}

/* The result of kernel(q, out) once computed into out with count bad. */
static PyObject *finish_into(KernelObject *self, PyObject *state, PyObject *q, PyObject *out,
                             Py_ssize_t bad)
{
    if (bad == DQG_NO_MEMORY)
        return PyErr_NoMemory();
    if (bad > 0) {
        /* NaN or infinity in q, found while computing (a free check): out holds the
         * meaningless efforts of those rows, and _general raises the library's error; or
         * q outside the plan's limits, and _general warns and computes */
        return kernel_general(self, state, q, out);
    }
    Py_INCREF(out);
    return out;
}

/* kernel(q, out) with out given: into out if both are the right buffers. Two ndarrays are
 * checked directly; any other buffers (and ndarrays that fail the direct check) through
 * the buffer protocol, which decides alone what is accepted. */
static PyObject *kernel_run_into(KernelObject *self, const PlanObject *plan, PyObject *state,
                                 PyObject *q, PyObject *out)
{
    enum { FLAGS = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT };
    const Py_ssize_t n = plan->n;
    Py_buffer qv, ov;
    Py_ssize_t bad;
    int fast;

    if (is_direct_array(q, n) && is_direct_array(out, n)) {
        PyArrayObject *qa = (PyArrayObject *)q;
        PyArrayObject *oa = (PyArrayObject *)out;
        const int nd = PyArray_NDIM(qa);
        const Py_ssize_t rows = nd == 2 ? PyArray_DIMS(qa)[0] : 1;
        const uintptr_t q0 = (uintptr_t)PyArray_DATA(qa);
        const uintptr_t o0 = (uintptr_t)PyArray_DATA(oa);
        const uintptr_t len = (uintptr_t)rows * (uintptr_t)n * sizeof(double);
        /* same shape, out writable, and out is q or apart from it (as overlap() and
         * same_memory() decide for buffers: both arrays are contiguous) */
        const int apart = len == 0 || q0 + len <= o0 || o0 + len <= q0;
        if (PyArray_NDIM(oa) == nd && PyArray_DIMS(oa)[0] == PyArray_DIMS(qa)[0] &&
            PyArray_ISWRITEABLE(oa) && (q0 == o0 || apart)) {
            bad = kernel_compute(self, plan, (const double *)PyArray_DATA(qa),
                                 (double *)PyArray_DATA(oa), rows, nd == 1);
            return finish_into(self, state, q, out, bad);
        }
    }
    /* a masked array's buffer would drop its mask: the careful path refuses it */
    if (!PyObject_CheckBuffer(q) || !PyObject_CheckBuffer(out) || is_masked(q) ||
        is_masked(out))
        return kernel_general(self, state, q, out);
    if (PyObject_GetBuffer(q, &qv, FLAGS) < 0) {
        PyErr_Clear();
        return kernel_general(self, state, q, out);
    }
    if (PyObject_GetBuffer(out, &ov, FLAGS | PyBUF_WRITABLE) < 0) {
        PyErr_Clear();
        PyBuffer_Release(&qv);
        return kernel_general(self, state, q, out);
    }
    /* a buffer misaligned for doubles goes to _general too, which computes into aligned
     * memory (gravity()) */
    fast = dqg_is_float64(&qv) && dqg_is_float64(&ov) && (qv.ndim == 1 || qv.ndim == 2) &&
           qv.shape[qv.ndim - 1] == n && same_shape(&qv, &ov) &&
           (!overlap(&qv, &ov) || same_memory(&qv, &ov)) && is_aligned(qv.buf) &&
           is_aligned(ov.buf);
    if (!fast) {
        PyBuffer_Release(&ov);
        PyBuffer_Release(&qv);
        return kernel_general(self, state, q, out);
    }
    bad = kernel_compute(self, plan, (const double *)qv.buf, (double *)ov.buf,
                         qv.ndim == 2 ? qv.shape[0] : 1, qv.ndim == 1);
    PyBuffer_Release(&ov);
    PyBuffer_Release(&qv);
    return finish_into(self, state, q, out, bad);
}

/* kernel(q) without out: for q a direct array (is_direct_array) the efforts go into a new
 * float64 array of q's shape, which is returned; anything else, or a NaN or infinity in q
 * (the new array is then dropped), goes to _general(q, None). */
static PyObject *kernel_run_new(KernelObject *self, const PlanObject *plan, PyObject *state,
                                PyObject *q)
{
    PyArrayObject *qa, *oa;
    npy_intp *dims;
    Py_ssize_t bad;
    int nd;

    if (!is_direct_array(q, plan->n))
        return kernel_general(self, state, q, Py_None);
    qa = (PyArrayObject *)q;
    nd = PyArray_NDIM(qa);
    dims = PyArray_DIMS(qa);
    oa = (PyArrayObject *)PyArray_SimpleNew(nd, dims, NPY_DOUBLE);
    if (oa == NULL)
        return NULL;
    /* q is held by the caller's reference: numpy refuses to resize an array referenced
     * elsewhere, as it would with a buffer view of it */
    bad = kernel_compute(self, plan, (const double *)PyArray_DATA(qa),
                         (double *)PyArray_DATA(oa), nd == 2 ? dims[0] : 1, nd == 1);
    if (bad == 0)
        return (PyObject *)oa;
    Py_DECREF(oa);
    if (bad == DQG_NO_MEMORY)
        return PyErr_NoMemory();
    /* NaN or infinity in q: _general raises the library's error (or q outside the
     * plan's limits: _general warns and computes) */
    return kernel_general(self, state, q, Py_None);
}

/* The call: a fast path, or _general for anything the fast paths do not take. */
static PyObject *kernel_run(KernelObject *self, PyObject *q, PyObject *out)
{
    PlanObject *plan = self->plan;
    PyObject *state = self->state;
    PyObject *result;
    if (plan == NULL)
        return kernel_general(self, state, q, out);
    /* this call's own references, both read here, once: _set_plan may replace them while
     * the GIL is released, or from Python code that getting a buffer can run, and the
     * call goes on with the pair it started with (the careful path too: it is given the
     * state) */
    Py_INCREF(plan);
    Py_XINCREF(state);
    result = out == Py_None ? kernel_run_new(self, plan, state, q)
                            : kernel_run_into(self, plan, state, q, out);
    Py_XDECREF(state);
    Py_DECREF(plan);
    return result;
}

/* Which argument a keyword names: 0 for q, 1 for out, -1 for neither. Keyword names that
 * Python code writes are interned, so the pointer comparisons decide; equality is for
 * names built at run time. */
static int keyword_index(PyObject *key)
{
    if (key == str_q)
        return 0;
    if (key == str_out)
        return 1;
    if (PyUnicode_Check(key)) {
        if (PyUnicode_CompareWithASCIIString(key, "q") == 0)
            return 0;
        if (PyUnicode_CompareWithASCIIString(key, "out") == 0)
            return 1;
    }
    return -1;
}

/* callable(*args, **dict(zip(kwnames, args[nargs:]))) through its type's tp_call. */
static PyObject *call_tp_call(PyObject *callable, PyObject *const *args, Py_ssize_t nargs,
                              PyObject *kwnames)
{
    const Py_ssize_t nk = kwnames != NULL ? PyTuple_GET_SIZE(kwnames) : 0;
    PyObject *tuple = PyTuple_New(nargs);
    PyObject *kwargs = NULL;
    PyObject *result = NULL;
    Py_ssize_t k;
    if (tuple == NULL)
        return NULL;
    for (k = 0; k < nargs; ++k) {
        Py_INCREF(args[k]);
        PyTuple_SET_ITEM(tuple, k, args[k]);
    }
    if (nk > 0) {
        kwargs = PyDict_New();
        if (kwargs == NULL)
            goto done;
        for (k = 0; k < nk; ++k)
            if (PyDict_SetItem(kwargs, PyTuple_GET_ITEM(kwnames, k), args[nargs + k]) < 0)
                goto done;
    }
    result = Py_TYPE(callable)->tp_call(callable, tuple, kwargs);
done:
    Py_XDECREF(kwargs);
    Py_DECREF(tuple);
    return result;
}

/* kernel(q, out=None): arguments by position or by name. */
static PyObject *kernel_vectorcall(PyObject *callable, PyObject *const *args, size_t nargsf,
                                   PyObject *kwnames)
{
    const Py_ssize_t nargs = PyVectorcall_NARGS(nargsf);
    PyObject *q = nargs >= 1 ? args[0] : NULL;
    PyObject *out = nargs >= 2 ? args[1] : NULL;
    if (Py_TYPE(callable)->tp_call != PyVectorcall_Call &&
        (Py_TYPE(callable)->tp_flags & Py_TPFLAGS_HAVE_VECTORCALL)) {
        /* a subclass whose __call__ was assigned after kernel_new gave it the vectorcall
         * flag (Python before 3.12 keeps the flag then): the flag goes, and its __call__
         * decides, this time and from now on (its super().__call__ comes back here and
         * computes) */
        Py_TYPE(callable)->tp_flags &= ~Py_TPFLAGS_HAVE_VECTORCALL;
        return call_tp_call(callable, args, nargs, kwnames);
    }
    if (nargs > 2) {
        PyErr_Format(PyExc_TypeError, "Kernel() takes at most 2 arguments (%zd given)", nargs);
        return NULL;
    }
    if (kwnames != NULL) {
        const Py_ssize_t nk = PyTuple_GET_SIZE(kwnames);
        Py_ssize_t k;
        for (k = 0; k < nk; ++k) {
            PyObject *key = PyTuple_GET_ITEM(kwnames, k);
            const int index = keyword_index(key);
            PyObject **slot;
            if (index == 0)
                slot = &q;
            else if (index == 1)
                slot = &out;
            else {
                PyErr_Format(PyExc_TypeError, "Kernel() got an unexpected keyword argument '%S'",
                             key);
                return NULL;
            }
            if (*slot != NULL) {
                PyErr_Format(PyExc_TypeError, "Kernel() got multiple values for argument '%S'",
                             key);
                return NULL;
            }
            *slot = args[nargs + k];
        }
    }
    if (q == NULL) {
        PyErr_SetString(PyExc_TypeError, "Kernel() missing required argument 'q'");
        return NULL;
    }
    return kernel_run((KernelObject *)callable, q, out == NULL ? Py_None : out);
}

static PyObject *kernel_new(PyTypeObject *type, PyObject *args, PyObject *kwds)
{
    KernelObject *self;
    /* Kernel itself takes no arguments; a subclass's __init__ takes its own */
    if (type == &KernelType &&
        (PyTuple_GET_SIZE(args) > 0 || (kwds != NULL && PyDict_GET_SIZE(kwds) > 0))) {
        PyErr_SetString(PyExc_TypeError, "Kernel() takes no arguments");
        return NULL;
    }
    /* Python before 3.12 does not pass the vectorcall flag on to a subclass defined in
     * Python, whose calls would then build a tuple (and a dict for keywords) and go
     * through tp_call: 60 to 200 ns of a call that costs 150. A subclass that keeps
     * Kernel's call gets the flag here; kernel_vectorcall defers to any __call__
     * assigned later. */
    if (type != &KernelType && type->tp_call == PyVectorcall_Call &&
        !(type->tp_flags & Py_TPFLAGS_HAVE_VECTORCALL))
        type->tp_flags |= Py_TPFLAGS_HAVE_VECTORCALL;
    self = (KernelObject *)type->tp_alloc(type, 0);
    if (self == NULL)
        return NULL;
    self->vectorcall = kernel_vectorcall;
    self->plan = NULL;
    self->state = NULL;
    self->threads = 1;
    self->weakrefs = NULL;
    return (PyObject *)self;
}

static void kernel_dealloc(KernelObject *self)
{
    if (self->weakrefs != NULL)
        PyObject_ClearWeakRefs((PyObject *)self);
    Py_CLEAR(self->plan);
    Py_CLEAR(self->state);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

PyDoc_STRVAR(kernel_set_plan_doc,
             "_set_plan(plan, state=None)\n\n"
             "Use plan (n + 1, PLAN_COLUMNS), g0 in its row n, columns 0:3, from the next\n"
             "call on; a call in progress finishes with the plan it started with. A Plan is\n"
             "used as it is; an array is checked and copied (Plan(plan)): later changes to\n"
             "it are not seen. state, any object (None for none), is replaced with the plan\n"
             "in the same step: each call reads the pair once, and hands the state it read\n"
             "to _general(q, out, state); without a state, _general(q, out).");

static PyObject *kernel_set_plan(KernelObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    PlanObject *plan, *old_plan;
    PyObject *state, *old_state;
    if (nargs < 1 || nargs > 2) {
        PyErr_Format(PyExc_TypeError, "_set_plan() takes 1 or 2 arguments (%zd given)", nargs);
        return NULL;
    }
    plan = plan_copy(args[0], NULL);
    if (plan == NULL)
        return NULL;
    state = nargs == 2 && args[1] != Py_None ? args[1] : NULL;
    Py_XINCREF(state);
    old_plan = self->plan;
    old_state = self->state;
    /* both stores with the GIL held and no Python code between them: a call sees the old
     * pair or the new one */
    self->plan = plan;
    self->state = state;
    Py_XDECREF(old_state);
    Py_XDECREF(old_plan);
    Py_RETURN_NONE;
}

PyDoc_STRVAR(kernel_set_threads_doc,
             "_set_threads(threads)\n\n"
             "Threads for a batch of at least PARALLEL_MIN_WORK joint evaluations, from 1.");

static PyObject *kernel_set_threads(KernelObject *self, PyObject *arg)
{
    const int threads = dqg_threads_of(arg);
    if (threads < 0)
        return NULL;
    self->threads = threads;
    Py_RETURN_NONE;
}

PyDoc_STRVAR(kernel_general_doc,
             "_general(q, out)\n\n"
             "Called for every argument the fast path does not take; a subclass converts\n"
             "and checks them. Kernel's own raises TypeError.");

static PyObject *kernel_general_default(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    (void)args;
    (void)nargs;
    PyErr_SetString(PyExc_TypeError,
                    "Kernel: q and out must be C-contiguous float64 arrays of one shape, (n,) or "
                    "(N, n), out writable and not overlapping q, q finite, and a plan set");
    return NULL;
}

static PyObject *kernel_get_plan(KernelObject *self, void *closure)
{
    (void)closure;
    if (self->plan == NULL)
        Py_RETURN_NONE;
    Py_INCREF(self->plan);
    return (PyObject *)self->plan;
}

static PyObject *kernel_get_state(KernelObject *self, void *closure)
{
    (void)closure;
    if (self->state == NULL)
        Py_RETURN_NONE;
    Py_INCREF(self->state);
    return self->state;
}

static PyObject *kernel_get_threads(KernelObject *self, void *closure)
{
    (void)closure;
    return PyLong_FromLong(self->threads);
}

static PyMethodDef kernel_methods[] = {
    {"_set_plan", (PyCFunction)(void (*)(void))kernel_set_plan, METH_FASTCALL,
     kernel_set_plan_doc},
    {"_set_threads", (PyCFunction)kernel_set_threads, METH_O, kernel_set_threads_doc},
    {"_general", (PyCFunction)(void (*)(void))kernel_general_default, METH_FASTCALL,
     kernel_general_doc},
    {NULL, NULL, 0, NULL},
};

static PyGetSetDef kernel_getset[] = {
    {"plan", (getter)kernel_get_plan, NULL,
     PyDoc_STR("The Plan in use (a read-only float64 buffer), or None."), NULL},
    {"_state", (getter)kernel_get_state, NULL,
     PyDoc_STR("The state set with the plan in use (_set_plan), or None."), NULL},
    {"threads", (getter)kernel_get_threads, NULL, PyDoc_STR("Threads for big batches."), NULL},
    {NULL, NULL, NULL, NULL, NULL},
};

PyDoc_STRVAR(kernel_doc,
             "Kernel()\n\n"
             "Gravity efforts for a control loop: kernel(q, out=None) -> out.\n\n"
             "q and out float64, C-contiguous, of one shape (n,) or (N, n), out writable and\n"
             "either q itself or apart from it, and every q finite: the efforts are computed\n"
             "into out, which is returned. Without out (or out=None), q a numpy.ndarray\n"
             "(not a subclass) of native float64, C-contiguous and aligned, (n,) or (N, n),\n"
             "and finite: into a new float64 array of q's shape. Any other arguments go to\n"
             "self._general(q, out), which a subclass defines (out is then undefined if q\n"
             "held NaN or infinity), and so does a q outside the limits of a Plan made with\n"
             "limits, or a buffer not aligned for doubles. Set the plan with _set_plan (a\n"
             "Plan, or an array it copies, and a state handed to _general) and the threads\n"
             "for big batches with _set_threads. Kernels support\n"
             "weak references: a subclass's __slots__ must not list __weakref__.");

static PyTypeObject KernelType = {
    DQG_TYPE_SLOTS("Kernel", KernelObject, kernel),
    .tp_vectorcall_offset = offsetof(KernelObject, vectorcall),
    .tp_call = PyVectorcall_Call,
    .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_BASETYPE | Py_TPFLAGS_HAVE_VECTORCALL,
    .tp_weaklistoffset = offsetof(KernelObject, weakrefs),
    .tp_methods = kernel_methods,
};

/* ------------------------------------------------------------------------------------ */
/* Module                                                                               */
/* ------------------------------------------------------------------------------------ */

static PyMethodDef core_methods[] = {
    {"gravity", (PyCFunction)(void (*)(void))core_gravity, METH_FASTCALL, gravity_doc},
    {"passes", (PyCFunction)(void (*)(void))core_passes, METH_FASTCALL, passes_doc},
    {"sincos", (PyCFunction)core_sincos, METH_O, sincos_doc},
    {"simd_target", (PyCFunction)core_simd_target, METH_NOARGS, simd_target_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef core_module = {
    PyModuleDef_HEAD_INIT,
    "dqgravity.fast._core",
    PyDoc_STR("The compiled gravity passes of dqgravity (dual-quaternion centroids)."),
    -1,
    core_methods,
    NULL,
    NULL,
    NULL,
    NULL,
};

/* The plan's columns as the C side reads them, for PLAN_LAYOUT: name, first column and
 * width (that of the packed field it fills, where there is one). */
#define FIELD_WIDTH(type, field) ((int)(sizeof(((type *)0)->field) / sizeof(double)))
static const struct dqg_column plan_layout[] = {
    {"rn", DQG_COL_RN, FIELD_WIDTH(struct dqg_down, rn)},
    {"rnu", DQG_COL_RNU, FIELD_WIDTH(struct dqg_down, rnu)},
    {"tn", DQG_COL_TN, FIELD_WIDTH(struct dqg_down, tn)},
    {"ru", DQG_COL_RU, FIELD_WIDTH(struct dqg_down, ru)},
    {"u", DQG_COL_U, FIELD_WIDTH(struct dqg_up, u)},
    {"slide", DQG_COL_SLIDE, 1},
    {"body", DQG_COL_BODY, FIELD_WIDTH(struct dqg_down, body)},
    {"parent", DQG_COL_PARENT, 1},
    {"turn", DQG_COL_TURN, 1},
};

PyMODINIT_FUNC PyInit__core(void)
{
    PyObject *m;
    str_general = PyUnicode_InternFromString("_general");
    str_q = PyUnicode_InternFromString("q");
    str_out = PyUnicode_InternFromString("out");
    if (str_general == NULL || str_q == NULL || str_out == NULL)
        return NULL;
    import_array(); /* returns NULL with ImportError if numpy cannot be imported */
    if (PyType_Ready(&PlanType) < 0 || PyType_Ready(&KernelType) < 0)
        return NULL;
    m = PyModule_Create(&core_module);
    if (m == NULL)
        return NULL;
    Py_INCREF(&KernelType);
    if (PyModule_AddObject(m, "Kernel", (PyObject *)&KernelType) < 0) {
        Py_DECREF(&KernelType);
        goto fail;
    }
    Py_INCREF(&PlanType);
    if (PyModule_AddObject(m, "Plan", (PyObject *)&PlanType) < 0) {
        Py_DECREF(&PlanType);
        goto fail;
    }
    if (PyModule_AddIntConstant(m, "PLAN_COLUMNS", DQG_PLAN_COLUMNS) < 0 ||
        PyModule_AddIntConstant(m, "LANES", DQG_LANES) < 0 ||
        PyModule_AddIntConstant(m, "LANES_MAX_JOINTS", DQG_LANES_MAX_JOINTS) < 0 ||
        PyModule_AddIntConstant(m, "PARALLEL_MIN_WORK", DQG_PARALLEL_MIN_WORK) < 0 ||
        PyModule_AddIntConstant(m, "MAX_THREADS", DQG_MAX_THREADS) < 0 ||
        PyModule_AddStringConstant(m, "THREADING", dqg_threading()) < 0)
        goto fail;
    {
        PyObject *range = PyFloat_FromDouble(DQG_SINCOS_RANGE);
        if (range == NULL || PyModule_AddObject(m, "SINCOS_RANGE", range) < 0) {
            Py_XDECREF(range);
            goto fail;
        }
    }
    {
        PyObject *layout =
            dqg_layout_dict(plan_layout, sizeof plan_layout / sizeof plan_layout[0]);
        if (layout == NULL || PyModule_AddObject(m, "PLAN_LAYOUT", layout) < 0) {
            Py_XDECREF(layout);
            goto fail;
        }
    }
    if (dqg_add_dynamics(m) < 0)
        goto fail;
    return m;

fail:
    Py_DECREF(m);
    return NULL;
}
