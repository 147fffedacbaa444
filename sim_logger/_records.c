/* _sim_logger_records: the per-step MCAP message records of sim_logger.mcap_log, packed in C.
 *
 * RunLogWriter packs every message record with struct (the reference path, always there).
 * Once a record layout has been written that way, its bytes are a template: the constants
 * (opcode, record length, channel id, encapsulation, frame ids, counts, zeros) are in place,
 * and these functions copy the template into the chunk buffer and write only the variable
 * fields, at offsets that mcap_log computes from the layout's struct format ("slots", one
 * little-endian uint32 per field). Values are converted as struct converts them
 * (PyFloat_AsDouble, PyFloat_Pack4/Pack8, range-checked integers), so the bytes are the same;
 * tests/test_cdr.py checks them against rosbags' serializer with and without this module.
 * Nothing here knows a layout: only which variable fields each message has, in order.
 *
 * On any error a Python exception is raised and nothing counts as written (the caller keeps
 * its chunk length); RunLogWriter then packs the same call with struct, which raises the
 * error users see. Values are read through ``__float__``/``__index__``, which may run Python
 * code: the bytearray stays exported during a call (it cannot be resized), sequences are read
 * as tuples (a list changed meanwhile cannot move their items), and a topic state is checked
 * again before its sequence is counted up.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

static void put_u32(char *p, uint32_t v) {
    p[0] = (char)(v & 0xff);
    p[1] = (char)((v >> 8) & 0xff);
    p[2] = (char)((v >> 16) & 0xff);
    p[3] = (char)((v >> 24) & 0xff);
}

static void put_u64(char *p, uint64_t v) {
    put_u32(p, (uint32_t)(v & 0xffffffffu));
    put_u32(p + 4, (uint32_t)(v >> 32));
}

/* The destination of one call: the chunk buffer, where the records start, and the slots. */
typedef struct {
    Py_buffer view;      /* the bytearray, exported while the call writes (no resize meanwhile) */
    char *base;          /* the bytearray's memory at the records' start */
    Py_ssize_t size;     /* bytes of the records (the template's length, times copies) */
    const char *slots;   /* uint32 little endian */
    Py_ssize_t n_slots;
    Py_ssize_t next;     /* the next slot to fill */
    Py_ssize_t offset;   /* the records' start in the bytearray */
} Target;

static uint32_t slot_at(const Target *t, Py_ssize_t k) {
    const unsigned char *s = (const unsigned char *)t->slots + 4 * k;
    return (uint32_t)s[0] | ((uint32_t)s[1] << 8) | ((uint32_t)s[2] << 16) | ((uint32_t)s[3] << 24);
}

/* The next slot's address, checked to hold ``width`` bytes inside the records. */
static char *next_field(Target *t, Py_ssize_t width) {
    if (t->next >= t->n_slots) {
        PyErr_SetString(PyExc_RuntimeError, "_sim_logger_records: fewer slots than fields");
        return NULL;
    }
    uint32_t at = slot_at(t, t->next++);
    if ((Py_ssize_t)at + width > t->size) {
        PyErr_SetString(PyExc_RuntimeError, "_sim_logger_records: a slot lies outside the record");
        return NULL;
    }
    return t->base + at;
}

static int put_double(Target *t, double x) {
    char *p = next_field(t, 8);
    return p == NULL ? -1 : PyFloat_Pack8(x, p, 1);
}

static int put_object_double(Target *t, PyObject *obj) {
    double x = PyFloat_AsDouble(obj);
    if (x == -1.0 && PyErr_Occurred()) return -1;
    return put_double(t, x);
}

static int put_float(Target *t, double x) {
    char *p = next_field(t, 4);
    return p == NULL ? -1 : PyFloat_Pack4(x, p, 1); /* OverflowError as struct's "f" */
}

static int put_uint32(Target *t, uint64_t v) {
    if (v > 0xffffffffu) {
        PyErr_SetString(PyExc_OverflowError, "_sim_logger_records: value out of range for uint32");
        return -1;
    }
    char *p = next_field(t, 4);
    if (p == NULL) return -1;
    put_u32(p, (uint32_t)v);
    return 0;
}

static int put_int32(Target *t, long long v) {
    if (v < INT32_MIN || v > INT32_MAX) {
        PyErr_SetString(PyExc_OverflowError, "_sim_logger_records: value out of range for int32");
        return -1;
    }
    char *p = next_field(t, 4);
    if (p == NULL) return -1;
    put_u32(p, (uint32_t)(int32_t)v);
    return 0;
}

static int put_object_int32(Target *t, PyObject *obj) {
    long long v = PyLong_AsLongLong(obj); /* __index__, as struct's "i" */
    if (v == -1 && PyErr_Occurred()) return -1;
    return put_int32(t, v);
}

static int put_object_uint32(Target *t, PyObject *obj) {
    long long v = PyLong_AsLongLong(obj);
    if (v == -1 && PyErr_Occurred()) return -1;
    if (v < 0) {
        PyErr_SetString(PyExc_OverflowError, "_sim_logger_records: negative value for uint32");
        return -1;
    }
    return put_uint32(t, (uint64_t)v);
}

static int put_bool(Target *t, PyObject *obj) {
    int b = PyObject_IsTrue(obj);
    if (b < 0) return -1;
    char *p = next_field(t, 1);
    if (p == NULL) return -1;
    *p = (char)b;
    return 0;
}

/* The next sequence number of a topic state, a list [channel id, next sequence]. */
static int read_sequence(PyObject *state, long long *seq) {
    if (!PyList_CheckExact(state) || PyList_GET_SIZE(state) != 2) {
        PyErr_SetString(PyExc_TypeError, "_sim_logger_records: a topic state is a list [channel, sequence]");
        return -1;
    }
    *seq = PyLong_AsLongLong(PyList_GET_ITEM(state, 1));
    if (*seq == -1 && PyErr_Occurred()) return -1;
    if (*seq < 0) {
        PyErr_SetString(PyExc_OverflowError, "_sim_logger_records: negative sequence number");
        return -1;
    }
    return 0;
}

/* A record's sequence number (``state[1]``), its log and publish time ``t``, and the header
 * stamp's sec, nanosec. The sequence is counted up by the caller's ``advance`` once every
 * field is written. */
static int put_head(Target *t, PyObject *state, uint64_t time_ns, int stamp) {
    long long seq;
    if (read_sequence(state, &seq) < 0 || put_uint32(t, (uint64_t)seq) < 0) return -1;
    char *p = next_field(t, 8);
    if (p == NULL) return -1;
    put_u64(p, time_ns);
    if ((p = next_field(t, 8)) == NULL) return -1;
    put_u64(p, time_ns);
    if (!stamp) return 0;
    uint64_t sec = time_ns / 1000000000u;
    if (sec > INT32_MAX) {
        PyErr_SetString(PyExc_OverflowError, "_sim_logger_records: time out of range for a ROS stamp");
        return -1;
    }
    return put_int32(t, (long long)sec) < 0 ? -1 : put_uint32(t, time_ns % 1000000000u);
}

/* Count each state's sequence up by ``by`` (after every field of the call is written). */
static int advance(PyObject *const *states, Py_ssize_t n, Py_ssize_t by) {
    for (Py_ssize_t k = 0; k < n; k++) {
        long long seq;
        if (read_sequence(states[k], &seq) < 0) return -1;
        PyObject *next = PyLong_FromLongLong(seq + by);
        if (next == NULL) return -1;
        PyList_SetItem(states[k], 1, next); /* steals the reference, releases the old one */
    }
    return 0;
}

/* A planar pose (x, y, yaw): x, y and the quaternion's z, w = sin, cos(yaw / 2). */
static int put_pose(Target *t, PyObject *pose, int quaternion) {
    PyObject *seq = PySequence_Tuple(pose);
    if (seq == NULL) return -1;
    Py_ssize_t n = PyTuple_GET_SIZE(seq);
    PyObject **items = ((PyTupleObject *)seq)->ob_item;
    int rc = -1;
    if (n != (quaternion ? 3 : 2)) {
        PyErr_SetString(PyExc_ValueError, "_sim_logger_records: a pose of the wrong length");
    } else if (put_object_double(t, items[0]) == 0 && put_object_double(t, items[1]) == 0) {
        rc = 0;
        if (quaternion) {
            double yaw = PyFloat_AsDouble(items[2]);
            if (yaw == -1.0 && PyErr_Occurred()) rc = -1;
            else rc = (put_double(t, sin(yaw / 2.0)) == 0 && put_double(t, cos(yaw / 2.0)) == 0) ? 0 : -1;
        }
    }
    Py_DECREF(seq);
    return rc;
}

static int put_pair(Target *t, PyObject *pair) { return put_pose(t, pair, 0); }

/* The records' destination: ``buf[offset:offset + size]``, copied from ``template`` ``copies``
 * times; ``buf`` exported until :c:func:`close_target`. */
static int open_target(Target *t, PyObject *buf, PyObject *offset_obj, PyObject *template, PyObject *slots,
                       Py_ssize_t copies) {
    if (!PyByteArray_CheckExact(buf) || !PyBytes_CheckExact(template) || !PyBytes_CheckExact(slots)) {
        PyErr_SetString(PyExc_TypeError, "_sim_logger_records: expected a bytearray, a bytes template and bytes slots");
        return -1;
    }
    Py_ssize_t offset = PyLong_AsSsize_t(offset_obj);
    if (offset == -1 && PyErr_Occurred()) return -1;
    if (PyObject_GetBuffer(buf, &t->view, PyBUF_WRITABLE) < 0) return -1;
    Py_ssize_t one = PyBytes_GET_SIZE(template);
    if (offset < 0 || copies < 0 || offset > t->view.len || (copies > 0 && one > (t->view.len - offset) / copies)) {
        PyBuffer_Release(&t->view);
        PyErr_SetString(PyExc_RuntimeError, "_sim_logger_records: the records do not fit in the buffer");
        return -1;
    }
    t->base = (char *)t->view.buf + offset;
    t->size = one;
    t->slots = PyBytes_AS_STRING(slots);
    t->n_slots = PyBytes_GET_SIZE(slots) / 4;
    t->next = 0;
    t->offset = offset;
    for (Py_ssize_t k = 0; k < copies; k++) memcpy(t->base + k * one, PyBytes_AS_STRING(template), (size_t)one);
    return 0;
}

static void close_target(Target *t) { PyBuffer_Release(&t->view); }

static int get_time(PyObject *obj, uint64_t *out) {
    unsigned long long v = PyLong_AsUnsignedLongLong(obj);
    if (v == (unsigned long long)-1 && PyErr_Occurred()) return -1;
    *out = (uint64_t)v;
    return 0;
}

static int get_double(PyObject *obj, double *out) {
    *out = PyFloat_AsDouble(obj);
    return (*out == -1.0 && PyErr_Occurred()) ? -1 : 0;
}

/* The scan's ranges as float32: a 1-D C-contiguous buffer of float64 (cast, as numpy's
 * astype) or float32 (copied). */
static int put_ranges(Target *t, PyObject *ranges, Py_ssize_t *beams) {
    Py_buffer view;
    if (PyObject_GetBuffer(ranges, &view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) return -1;
    int rc = -1;
    const char *f = view.format ? view.format : "B";
    if (*f == '=' || *f == '@' || (*f == '<' && PY_LITTLE_ENDIAN)) f++;
    if (view.ndim != 1 || (strcmp(f, "d") != 0 && strcmp(f, "f") != 0)) {
        PyErr_SetString(PyExc_TypeError, "_sim_logger_records: ranges must be 1-D float64 or float32");
    } else {
        Py_ssize_t n = view.shape[0];
        *beams = n;
        char *p = next_field(t, 4 * n);
        if (p != NULL) {
            if (f[0] == 'f' && PY_LITTLE_ENDIAN) {
                memcpy(p, view.buf, (size_t)(4 * n));
            } else {
                const double *d = (const double *)view.buf;
                const float *fl = (const float *)view.buf;
                for (Py_ssize_t k = 0; k < n; k++) {
                    float x = f[0] == 'f' ? fl[k] : (float)d[k];
                    uint32_t bits;
                    memcpy(&bits, &x, 4);
                    put_u32(p + 4 * k, bits);
                }
            }
            rc = 0;
        }
    }
    PyBuffer_Release(&view);
    return rc;
}

#define CHECK(expr) \
    if ((expr) < 0) return -1

/* ``nargs`` is ``want``, or a TypeError naming ``name``. */
static int check_nargs(Py_ssize_t nargs, Py_ssize_t want, const char *name) {
    if (nargs == want) return 0;
    PyErr_Format(PyExc_TypeError, "%s() takes %zd arguments (%zd given)", name, want, nargs);
    return -1;
}

/* After the fields: every slot filled (else the layout and this packer disagree), the
 * states' sequences counted up by ``by``; the end offset of ``copies`` records. */
static PyObject *finish(Target *t, PyObject *states, Py_ssize_t by, Py_ssize_t copies, const char *name) {
    if (t->next != t->n_slots) {
        PyErr_Format(PyExc_RuntimeError, "%s(): more slots than fields", name);
        return NULL;
    }
    if (advance(((PyTupleObject *)states)->ob_item, PyTuple_GET_SIZE(states), by) < 0) return NULL;
    return PyLong_FromSsize_t(t->offset + copies * t->size);
}

/* /scan, /odom, /ground_truth, /tf and (object_xy not None) /revtool/object; ``st``: their states. */
static int fill_boundary(Target *t, PyObject *const *args, PyObject *const *st, int with_object) {
    uint64_t time_ns;
    double amin, ainc, rmin, rmax;
    CHECK(get_time(args[4], &time_ns));
    CHECK(get_double(args[6], &amin));
    CHECK(get_double(args[7], &ainc));
    CHECK(get_double(args[8], &rmin));
    CHECK(get_double(args[9], &rmax));
    /* /scan; angle_max needs the beam count: its slot is filled after the ranges' */
    CHECK(put_head(t, st[0], time_ns, 1));
    CHECK(put_float(t, amin));
    Py_ssize_t angle_max_slot = t->next++;
    CHECK(put_float(t, ainc));
    CHECK(put_float(t, rmin));
    CHECK(put_float(t, rmax));
    Py_ssize_t beams_slot = t->next++;
    Py_ssize_t beams = 0;
    CHECK(put_ranges(t, args[5], &beams));
    Py_ssize_t after = t->next;
    t->next = angle_max_slot;
    CHECK(put_float(t, amin + ainc * (double)(beams > 1 ? beams - 1 : 0)));
    t->next = beams_slot;
    CHECK(put_uint32(t, (uint64_t)beams));
    t->next = after;
    /* /odom, /ground_truth, /tf */
    CHECK(put_head(t, st[1], time_ns, 1));
    CHECK(put_pose(t, args[10], 1));
    CHECK(put_head(t, st[2], time_ns, 1));
    CHECK(put_pose(t, args[11], 1));
    CHECK(put_head(t, st[3], time_ns, 1));
    CHECK(put_pose(t, args[10], 1));
    if (with_object) {
        CHECK(put_head(t, st[4], time_ns, 1));
        CHECK(put_pair(t, args[12]));
    }
    return 0;
}

/* boundary(buf, offset, template, slots, t, ranges, angle_min, angle_increment, range_min,
 *          range_max, odom_pose, truth_pose, object_xy, states) -> end offset
 *
 * /scan, /odom, /ground_truth, /tf and (object_xy not None) /revtool/object at ``t``
 * (absolute ns). Slots, per record: sequence, log time, publish time, stamp sec, nanosec,
 * then scan: angle_min, angle_max, angle_increment, range_min, range_max, beams, ranges;
 * odometry: x, y, qz, qw (twice: odom, ground truth); tf: x, y, qz, qw; object: x, y. */
static PyObject *boundary(PyObject *module, PyObject *const *args, Py_ssize_t nargs) {
    (void)module;
    if (check_nargs(nargs, 14, "boundary") < 0) return NULL;
    int with_object = args[12] != Py_None;
    PyObject *states = PySequence_Tuple(args[13]);
    if (states == NULL) return NULL;
    PyObject *result = NULL;
    Target t;
    if (PyTuple_GET_SIZE(states) != 4 + with_object) {
        PyErr_SetString(PyExc_TypeError, "boundary(): one topic state per record");
    } else if (open_target(&t, args[0], args[1], args[2], args[3], 1) == 0) {
        int rc = fill_boundary(&t, args, ((PyTupleObject *)states)->ob_item, with_object);
        close_target(&t);
        if (rc == 0) result = finish(&t, states, 1, 1, "boundary");
    }
    Py_DECREF(states);
    return result;
}

static int fill_action(Target *t, PyObject *const *args) {
    uint64_t start_ns, end_ns;
    CHECK(get_time(args[5], &start_ns));
    CHECK(get_time(args[6], &end_ns));
    CHECK(put_head(t, args[4], end_ns, 1));
    uint64_t sec0 = start_ns / 1000000000u;
    if (sec0 > INT32_MAX) {
        PyErr_SetString(PyExc_OverflowError, "action(): start time out of range for a ROS stamp");
        return -1;
    }
    CHECK(put_int32(t, (long long)sec0));
    CHECK(put_uint32(t, start_ns % 1000000000u));
    CHECK(put_object_uint32(t, args[7])); /* episode, step: uint32 */
    CHECK(put_object_uint32(t, args[8]));
    CHECK(put_object_int32(t, args[9]));
    CHECK(put_pair(t, args[10]));
    CHECK(put_pair(t, args[11]));
    CHECK(put_pair(t, args[12]));
    CHECK(put_bool(t, args[13]));
    CHECK(put_bool(t, args[14]));
    CHECK(put_object_double(t, args[15]));
    return put_object_double(t, args[16]);
}

/* action(buf, offset, template, slots, state, start_t, end_t, episode, step, action_id,
 *        action_vec, achieved_delta, odom_delta, collision, stalled, completed, reward)
 *        -> end offset
 *
 * One revtool_msgs/ActionStep at ``end_t`` (absolute ns). Slots: sequence, log time,
 * publish time, stamp sec, nanosec, start sec, nanosec, episode, step, action_id, the three
 * vectors (6), collision, stalled, completed, reward. */
static PyObject *action(PyObject *module, PyObject *const *args, Py_ssize_t nargs) {
    (void)module;
    if (check_nargs(nargs, 17, "action") < 0) return NULL;
    PyObject *states = PyTuple_Pack(1, args[4]);
    if (states == NULL) return NULL;
    PyObject *result = NULL;
    Target t;
    if (open_target(&t, args[0], args[1], args[2], args[3], 1) == 0) {
        int rc = fill_action(&t, args);
        close_target(&t);
        if (rc == 0) result = finish(&t, states, 1, 1, "action");
    }
    Py_DECREF(states);
    return result;
}

/* One Twist record per command of ``commands`` (a tuple), each from the template. */
static int fill_twists(Target *t, PyObject *state, PyObject *commands, uint64_t time_offset) {
    long long first;
    CHECK(read_sequence(state, &first));
    char *base = t->base;
    for (Py_ssize_t k = 0; k < PyTuple_GET_SIZE(commands); k++) {
        PyObject *cmd = PyTuple_GET_ITEM(commands, k);
        if (!PyTuple_CheckExact(cmd) || PyTuple_GET_SIZE(cmd) != 3) {
            PyErr_SetString(PyExc_TypeError, "twists(): each command is a tuple (t, v, w)");
            return -1;
        }
        uint64_t time_ns;
        t->base = base + k * t->size;
        t->next = 0;
        CHECK(put_uint32(t, (uint64_t)(first + k)));
        CHECK(get_time(PyTuple_GET_ITEM(cmd, 0), &time_ns));
        time_ns += time_offset;
        char *p = next_field(t, 8);
        if (p == NULL) return -1;
        put_u64(p, time_ns);
        if ((p = next_field(t, 8)) == NULL) return -1;
        put_u64(p, time_ns);
        CHECK(put_object_double(t, PyTuple_GET_ITEM(cmd, 1)));
        CHECK(put_object_double(t, PyTuple_GET_ITEM(cmd, 2)));
        if (t->next != t->n_slots) {
            PyErr_SetString(PyExc_RuntimeError, "twists(): more slots than fields");
            return -1;
        }
    }
    t->base = base;
    t->next = t->n_slots; /* each record's slots were checked in the loop */
    return 0;
}

/* twists(buf, offset, template, slots, state, commands, time_offset) -> end offset
 *
 * One geometry_msgs/Twist record per command ``(t, v, w)`` (t: simulation ns, the record's
 * time ``t + time_offset``), back to back, each from ``template``. Slots of one record:
 * sequence, log time, publish time, linear.x, angular.z. */
static PyObject *twists(PyObject *module, PyObject *const *args, Py_ssize_t nargs) {
    (void)module;
    if (check_nargs(nargs, 7, "twists") < 0) return NULL;
    uint64_t time_offset;
    if (get_time(args[6], &time_offset) < 0) return NULL;
    PyObject *commands = PySequence_Tuple(args[5]);
    if (commands == NULL) return NULL;
    PyObject *states = PyTuple_Pack(1, args[4]);
    PyObject *result = NULL;
    Target t;
    if (states != NULL && open_target(&t, args[0], args[1], args[2], args[3], PyTuple_GET_SIZE(commands)) == 0) {
        int rc = fill_twists(&t, args[4], commands, time_offset);
        close_target(&t);
        if (rc == 0) result = finish(&t, states, PyTuple_GET_SIZE(commands), PyTuple_GET_SIZE(commands), "twists");
    }
    Py_XDECREF(states);
    Py_DECREF(commands);
    return result;
}

static PyMethodDef methods[] = {
    {"boundary", (PyCFunction)(void (*)(void))boundary, METH_FASTCALL, "A step boundary's records (see the C source)."},
    {"action", (PyCFunction)(void (*)(void))action, METH_FASTCALL, "An ActionStep record (see the C source)."},
    {"twists", (PyCFunction)(void (*)(void))twists, METH_FASTCALL, "Twist records, one per command (see the C source)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module_def = {
    PyModuleDef_HEAD_INIT, "_sim_logger_records",
    "sim_logger.mcap_log's per-step message records packed in C from templates (same bytes as struct).", -1, methods,
    NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__sim_logger_records(void) { return PyModule_Create(&module_def); }
