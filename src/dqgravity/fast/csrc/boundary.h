/*
 * The Python boundary's shared parts: what module.c (the gravity passes, Plan, Kernel)
 * and dynmodule.c (the dynamics, DynamicsPlan) both use, defined in boundary.c (or inline
 * here). Included after Python.h.
 */
#ifndef DQG_BOUNDARY_H
#define DQG_BOUNDARY_H

#include <stddef.h>

/* Below this many joint evaluations (rows x joints, a few microseconds) a call keeps the
 * GIL: releasing and taking it back costs as much as a few joints, and other threads wait
 * little. */
#define DQG_RELEASE_GIL_MIN_WORK 256

/* The start of a static type object's initializer for one of the module's classes: its
 * name (after "dqgravity.fast._core."), the struct of its instances, and the slots named
 * after prefix: prefix_dealloc, prefix_doc, prefix_getset and prefix_new. The type's own
 * further slots (its flags at least) follow. */
#define DQG_TYPE_SLOTS(name, object, prefix)                                               \
    PyVarObject_HEAD_INIT(NULL, 0)                                                         \
    .tp_name = "dqgravity.fast._core." name, .tp_basicsize = sizeof(object),               \
    .tp_dealloc = (destructor)prefix##_dealloc, .tp_doc = prefix##_doc,                    \
    .tp_getset = prefix##_getset, .tp_new = prefix##_new

/* A float64 element type: "d", optionally with a native byte-order prefix. */
static inline int dqg_is_float64(const Py_buffer *view)
{
    const char *f = view->format;
    if (view->itemsize != 8 || f == NULL)
        return 0;
#if PY_LITTLE_ENDIAN
    if (*f == '@' || *f == '=' || *f == '<')
        ++f;
#else
    if (*f == '@' || *f == '=' || *f == '>' || *f == '!')
        ++f;
#endif
    return f[0] == 'd' && f[1] == '\0';
}

/* view of obj as a C-contiguous float64 buffer, writable if asked: 0, or -1 with TypeError
 * for an object that is not such a buffer, ValueError for a read-only one asked writable. */
int dqg_get_float64(PyObject *obj, Py_buffer *view, const char *name, int writable);

/* Frees an instance of one of the module's types and the PyMem blocks it holds (any of
 * them may be NULL): its dealloc. */
void dqg_free_object(PyObject *self, void *a, void *b, void *c);

/* threads as an int in [1, DQG_MAX_THREADS], or -1 with an exception (ValueError, or
 * PyLong_AsLong's). */
int dqg_threads_of(PyObject *obj);

/* A PyMem copy of a float64 buffer of shape (rows, cols) (rows < 0: any rows), its row
 * count in *rows_out; NULL with TypeError, ValueError or MemoryError. */
double *dqg_copy_matrix(PyObject *obj, const char *name, Py_ssize_t rows, Py_ssize_t cols,
                        Py_ssize_t *rows_out);

/* A named span of a plan's columns, for the module's layouts: name, first column, width. */
struct dqg_column {
    const char *name;
    int start, width;
};

/* {name: (start, stop)} of a table of count columns, or NULL with an exception. */
PyObject *dqg_layout_dict(const struct dqg_column *table, size_t count);

/* Adds DynamicsPlan, the dynamics' calls and their layouts to the module (dynmodule.c): 0,
 * or -1 with an exception. */
int dqg_add_dynamics(PyObject *module);

#endif
