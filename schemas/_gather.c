/* Payload copies for the replay's hot path (schemas/gather.py: the Python side and its
 * fallback).
 *
 * A run of messages whose payloads lie in other buffers (decompressed chunks, bus samples)
 * becomes one bytes object without a bytes object per message (~0.5 us each in Python, the
 * largest per-message cost left in a replay; README "Replay speed").
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>
#include <string.h>

/* Both index buffers hold int64 values and the same count of them. */
static int
index_pair(Py_buffer *starts, Py_buffer *sizes, Py_ssize_t *n)
{
    if (starts->len % 8 || sizes->len != starts->len) {
        PyErr_SetString(PyExc_ValueError, "starts and sizes: int64 arrays of one length");
        return -1;
    }
    *n = starts->len / 8;
    return 0;
}

/* records(heads, head_size, buffers, which, starts, sizes) -> bytes: for each message i,
 * heads[i * head_size:(i + 1) * head_size] then buffers[which[i]][starts[i]:+sizes[i]]:
 * a run of MCAP message records from their packed headers and payloads kept where they
 * arrived (the collector's batch samples). */
static PyObject *
records(PyObject *self, PyObject *args)
{
    Py_buffer heads, wh, st, sz;
    Py_ssize_t head_size, n;
    PyObject *buffers, *out = NULL;

    if (!PyArg_ParseTuple(args, "y*nO!y*y*y*", &heads, &head_size, &PyTuple_Type, &buffers,
                          &wh, &st, &sz))
        return NULL;
    if (index_pair(&st, &sz, &n) < 0)
        goto done;
    if (wh.len != st.len || head_size < 0 || heads.len != n * head_size) {
        PyErr_SetString(PyExc_ValueError, "records: one header and one buffer index per message");
        goto done;
    }
    const int64_t *which = wh.buf, *starts = st.buf, *sizes = sz.buf;
    Py_ssize_t nbuf = PyTuple_GET_SIZE(buffers);
    int64_t total = (int64_t)heads.len;
    for (Py_ssize_t i = 0; i < n; i++) {
        if (which[i] < 0 || which[i] >= nbuf) {
            PyErr_Format(PyExc_ValueError, "message %zd: no buffer %lld", i, (long long)which[i]);
            goto done;
        }
        PyObject *b = PyTuple_GET_ITEM(buffers, which[i]);
        if (!PyBytes_Check(b)) {
            PyErr_SetString(PyExc_TypeError, "records: buffers must be bytes");
            goto done;
        }
        if (starts[i] < 0 || sizes[i] < 0 || starts[i] + sizes[i] > PyBytes_GET_SIZE(b)) {
            PyErr_Format(PyExc_ValueError, "segment %zd [%lld, +%lld) outside %zd bytes", i,
                         (long long)starts[i], (long long)sizes[i], PyBytes_GET_SIZE(b));
            goto done;
        }
        total += sizes[i];
    }
    out = PyBytes_FromStringAndSize(NULL, (Py_ssize_t)total);
    if (out == NULL)
        goto done;
    char *dst = PyBytes_AS_STRING(out);
    const char *head = heads.buf;
    for (Py_ssize_t i = 0; i < n; i++) {
        memcpy(dst, head + i * head_size, (size_t)head_size);
        dst += head_size;
        memcpy(dst, PyBytes_AS_STRING(PyTuple_GET_ITEM(buffers, which[i])) + starts[i],
               (size_t)sizes[i]);
        dst += sizes[i];
    }
done:
    PyBuffer_Release(&heads);
    PyBuffer_Release(&wh);
    PyBuffer_Release(&st);
    PyBuffer_Release(&sz);
    return out;
}

static PyMethodDef methods[] = {
    {"records", records, METH_VARARGS,
     "records(heads, head_size, buffers, which, starts, sizes) -> bytes"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_gather", "Payload copies for the replay's hot path.", -1, methods,
};

PyMODINIT_FUNC
PyInit__gather(void)
{
    return PyModule_Create(&module);
}
