/*
 * The Python boundary's shared functions (boundary.h): what module.c (the gravity passes,
 * Plan, Kernel) and dynmodule.c (the dynamics, DynamicsPlan) both call, defined here so
 * that neither file depends on the other for them.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <stddef.h>
#include <string.h>

#include "batch.h"
#include "boundary.h"

/* view of obj as a C-contiguous float64 buffer, writable if asked. Raises TypeError for
 * an object that is not such a buffer, ValueError for a read-only one asked writable. */
int dqg_get_float64(PyObject *obj, Py_buffer *view, const char *name, int writable)
{
    const int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT;
    if (!PyObject_CheckBuffer(obj)) {
        PyErr_Format(PyExc_TypeError, "%s must be a C-contiguous float64 buffer, got %.200s",
                     name, Py_TYPE(obj)->tp_name);
        return -1;
    }
    if (PyObject_GetBuffer(obj, view, flags | (writable ? PyBUF_WRITABLE : 0)) < 0) {
        if (!PyErr_ExceptionMatches(PyExc_BufferError) &&
            !PyErr_ExceptionMatches(PyExc_ValueError) &&
            !PyErr_ExceptionMatches(PyExc_TypeError))
            return -1; /* MemoryError and the like: as they are */
        PyErr_Clear();
        if (writable && PyObject_GetBuffer(obj, view, flags) == 0) {
            const int float64 = dqg_is_float64(view);
            PyBuffer_Release(view);
            if (float64)
                PyErr_Format(PyExc_ValueError, "%s is read-only", name);
            else
                PyErr_Format(PyExc_TypeError, "%s must be float64 (format 'd')", name);
            return -1;
        }
        PyErr_Clear();
        PyErr_Format(PyExc_TypeError, "%s must be a C-contiguous float64 buffer", name);
        return -1;
    }
    if (!dqg_is_float64(view)) {
        PyErr_Format(PyExc_TypeError,
                     "%s must be float64 (format 'd'), got format '%s' of %zd-byte items", name,
                     view->format == NULL ? "B" : view->format, view->itemsize);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

int dqg_threads_of(PyObject *obj)
{
    const long threads = PyLong_AsLong(obj);
    if (threads == -1 && PyErr_Occurred())
        return -1;
    if (threads < 1 || threads > DQG_MAX_THREADS) {
        PyErr_Format(PyExc_ValueError, "threads must be in [1, %d], got %ld", DQG_MAX_THREADS,
                     threads);
        return -1;
    }
    return (int)threads;
}


void dqg_free_object(PyObject *self, void *a, void *b, void *c)
{
    PyMem_Free(a);
    PyMem_Free(b);
    PyMem_Free(c);
    Py_TYPE(self)->tp_free(self);
}

/* A PyMem copy (memcpy: any alignment) of a C-contiguous float64 buffer of shape (rows,
 * cols) (rows < 0: any rows), its row count in *rows_out; NULL with an exception (TypeError
 * as dqg_get_float64, ValueError for the shape, MemoryError). The copies of a Plan's limits
 * and of a DynamicsPlan's arrays (dynmodule.c). */
double *dqg_copy_matrix(PyObject *obj, const char *name, Py_ssize_t rows, Py_ssize_t cols,
                        Py_ssize_t *rows_out)
{
    Py_buffer view;
    double *copy;
    if (dqg_get_float64(obj, &view, name, 0) < 0)
        return NULL;
    if (view.ndim != 2 || (rows >= 0 && view.shape[0] != rows) || view.shape[1] != cols) {
        PyErr_Format(PyExc_ValueError, "%s must have shape (%zd, %zd)", name, rows, cols);
        PyBuffer_Release(&view);
        return NULL;
    }
    copy = (double *)PyMem_Malloc(view.len > 0 ? (size_t)view.len : 1);
    if (copy == NULL) {
        PyBuffer_Release(&view);
        PyErr_NoMemory();
        return NULL;
    }
    memcpy(copy, view.buf, (size_t)view.len);
    *rows_out = view.shape[0];
    PyBuffer_Release(&view);
    return copy;
}

PyObject *dqg_layout_dict(const struct dqg_column *table, size_t count)
{
    PyObject *d = PyDict_New();
    size_t k;
    if (d == NULL)
        return NULL;
    for (k = 0; k < count; ++k) {
        PyObject *span = Py_BuildValue("(ii)", table[k].start, table[k].start + table[k].width);
        if (span == NULL || PyDict_SetItemString(d, table[k].name, span) < 0) {
            Py_XDECREF(span);
            Py_DECREF(d);
            return NULL;
        }
        Py_DECREF(span);
    }
    return d;
}

