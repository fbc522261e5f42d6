/* The state's bytes handed to the middleware by a thread of their own, in C: the realtime
 * loop copies each state into a ring (a few hundred nanoseconds, no wait) and a POSIX thread
 * that never touches Python calls rcl_publish_serialized_message on them, in order
 * (pgbox_sim/node/state_publisher.py says why). The function is given as an address (from
 * ctypes), so this module links against nothing of ROS.
 *
 * Sender(publish_fn_address, publisher_address, capacity, slot_bytes)
 *   push(bytes)   queue one state; on a full ring it waits for room (the GIL let go):
 *                 no state is ever dropped, a middleware more than the ring behind slows
 *                 the loop instead (counted: waited, wait_max_s)
 *   stats()       dict: published, waited, failed, oversize, queued, max_queued,
 *                 call_max_s, wait_max_s, last_error
 *   close()       publish what is queued, then end the thread (waits for it)
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <pthread.h>
#include <stdint.h>
#include <string.h>
#include <time.h>

typedef struct {               /* rcl_serialized_message_t (rcutils_uint8_array_t) */
    uint8_t *buffer;
    size_t buffer_length;
    size_t buffer_capacity;
    void *allocator[5];        /* four functions and a state: not used to publish */
} serialized_t;

typedef int (*publish_fn)(const void *publisher, const serialized_t *message, void *allocation);

typedef struct {
    PyObject_HEAD
    publish_fn publish;
    void *publisher;
    size_t capacity, slot;
    uint8_t *ring, *out;
    size_t *lengths;
    unsigned long long head, tail;     /* next to write, next to send */
    pthread_mutex_t mutex;
    pthread_cond_t ready, room;
    int stop, running;
    pthread_t thread;
    unsigned long long published, waited, failed, oversize, max_queued;
    double call_max_s, wait_max_s;
    int last_error;
} Sender;

static double now_s(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void *run(void *arg) {
    Sender *s = (Sender *)arg;
    serialized_t msg;
    memset(&msg, 0, sizeof msg);
    for (;;) {
        pthread_mutex_lock(&s->mutex);
        while (s->head == s->tail && !s->stop)
            pthread_cond_wait(&s->ready, &s->mutex);
        if (s->head == s->tail) {      /* stopping, and nothing left */
            pthread_mutex_unlock(&s->mutex);
            return NULL;
        }
        size_t i = (size_t)(s->tail % s->capacity), n = s->lengths[i];
        memcpy(s->out, s->ring + i * s->slot, n);   /* the ring slot may be reused at once */
        s->tail++;
        pthread_cond_signal(&s->room);
        pthread_mutex_unlock(&s->mutex);
        msg.buffer = s->out;
        msg.buffer_length = msg.buffer_capacity = n;
        double t0 = now_s();
        int ret = s->publish(s->publisher, &msg, NULL);
        double held = now_s() - t0;
        pthread_mutex_lock(&s->mutex);
        if (ret == 0)
            s->published++;
        else {
            s->failed++;
            s->last_error = ret;
        }
        if (held > s->call_max_s)
            s->call_max_s = held;
        pthread_mutex_unlock(&s->mutex);
    }
}

static int Sender_init(Sender *s, PyObject *args, PyObject *kwds) {
    unsigned long long fn, pub;
    Py_ssize_t capacity, slot;
    static char *names[] = {"publish_fn", "publisher", "capacity", "slot_bytes", NULL};
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "KKnn", names, &fn, &pub, &capacity, &slot))
        return -1;
    if (!fn || !pub || capacity < 1 || slot < 1) {
        PyErr_SetString(PyExc_ValueError, "Sender: publish_fn and publisher must be non-null, "
                                          "capacity and slot_bytes >= 1");
        return -1;
    }
    if (s->running) {
        PyErr_SetString(PyExc_RuntimeError, "Sender: initialised already");
        return -1;
    }
    s->publish = (publish_fn)(uintptr_t)fn;
    s->publisher = (void *)(uintptr_t)pub;
    s->capacity = (size_t)capacity;
    s->slot = (size_t)slot;
    s->ring = PyMem_RawMalloc(s->capacity * s->slot);
    s->out = PyMem_RawMalloc(s->slot);
    s->lengths = PyMem_RawCalloc(s->capacity, sizeof(size_t));
    if (!s->ring || !s->out || !s->lengths) {
        PyErr_NoMemory();
        return -1;
    }
    pthread_mutex_init(&s->mutex, NULL);
    pthread_cond_init(&s->ready, NULL);
    pthread_cond_init(&s->room, NULL);
    if (pthread_create(&s->thread, NULL, run, s) != 0) {
        PyErr_SetString(PyExc_OSError, "Sender: the thread could not be started");
        return -1;
    }
    s->running = 1;
    return 0;
}

static PyObject *Sender_push(Sender *s, PyObject *arg) {
    Py_buffer view;
    if (PyObject_GetBuffer(arg, &view, PyBUF_SIMPLE) < 0)
        return NULL;
    if (!s->running) {
        PyBuffer_Release(&view);
        PyErr_SetString(PyExc_RuntimeError, "Sender: closed");
        return NULL;
    }
    pthread_mutex_lock(&s->mutex);
    if (s->head - s->tail == s->capacity && !s->stop) {   /* full: wait for room */
        double t0 = now_s();
        s->waited++;
        /* never wait for the GIL with the mutex held (stats() takes it under the GIL) */
        pthread_mutex_unlock(&s->mutex);
        Py_BEGIN_ALLOW_THREADS
        pthread_mutex_lock(&s->mutex);
        while (s->head - s->tail == s->capacity && !s->stop)
            pthread_cond_wait(&s->room, &s->mutex);
        pthread_mutex_unlock(&s->mutex);
        Py_END_ALLOW_THREADS
        pthread_mutex_lock(&s->mutex);   /* the only producer: the room is still there */
        double held = now_s() - t0;
        if (held > s->wait_max_s)
            s->wait_max_s = held;
    }
    if ((size_t)view.len > s->slot || s->head - s->tail == s->capacity)
        s->oversize++;
    else {
        size_t i = (size_t)(s->head % s->capacity);
        memcpy(s->ring + i * s->slot, view.buf, (size_t)view.len);
        s->lengths[i] = (size_t)view.len;
        s->head++;
        if (s->head - s->tail > s->max_queued)
            s->max_queued = s->head - s->tail;
        pthread_cond_signal(&s->ready);
    }
    pthread_mutex_unlock(&s->mutex);
    PyBuffer_Release(&view);
    Py_RETURN_NONE;
}

static PyObject *Sender_stats(Sender *s, PyObject *unused) {
    pthread_mutex_lock(&s->mutex);
    PyObject *d = Py_BuildValue(
        "{s:K,s:K,s:K,s:K,s:K,s:K,s:d,s:d,s:i}", "published", s->published, "waited",
        s->waited, "failed", s->failed, "oversize", s->oversize, "queued", s->head - s->tail,
        "max_queued", s->max_queued, "call_max_s", s->call_max_s, "wait_max_s", s->wait_max_s,
        "last_error", s->last_error);
    pthread_mutex_unlock(&s->mutex);
    return d;
}

static void stop_thread(Sender *s) {
    if (!s->running)
        return;
    pthread_mutex_lock(&s->mutex);
    s->stop = 1;
    pthread_cond_signal(&s->ready);
    pthread_cond_broadcast(&s->room);
    pthread_mutex_unlock(&s->mutex);
    pthread_join(s->thread, NULL);
    s->running = 0;
}

static PyObject *Sender_close(Sender *s, PyObject *unused) {
    Py_BEGIN_ALLOW_THREADS
    stop_thread(s);
    Py_END_ALLOW_THREADS
    Py_RETURN_NONE;
}

static void Sender_dealloc(Sender *s) {
    Py_BEGIN_ALLOW_THREADS
    stop_thread(s);
    Py_END_ALLOW_THREADS
    PyMem_RawFree(s->ring);
    PyMem_RawFree(s->out);
    PyMem_RawFree(s->lengths);
    Py_TYPE(s)->tp_free((PyObject *)s);
}

static PyMethodDef Sender_methods[] = {
    {"push", (PyCFunction)Sender_push, METH_O, "Queue one state's bytes."},
    {"stats", (PyCFunction)Sender_stats, METH_NOARGS, "The counts, as a dict."},
    {"close", (PyCFunction)Sender_close, METH_NOARGS,
     "Publish what is queued, then end the thread."},
    {NULL, NULL, 0, NULL}};

static PyTypeObject SenderType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "pgbox_sim.node._state_sender.Sender",
    .tp_basicsize = sizeof(Sender),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "A ring of serialized states and the thread that publishes them.",
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Sender_init,
    .tp_dealloc = (destructor)Sender_dealloc,
    .tp_methods = Sender_methods,
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_state_sender",
                                    "The state's bytes published by a C thread.", -1, NULL};

PyMODINIT_FUNC PyInit__state_sender(void) {
    if (PyType_Ready(&SenderType) < 0)
        return NULL;
    PyObject *m = PyModule_Create(&module);
    if (!m)
        return NULL;
    Py_INCREF(&SenderType);
    if (PyModule_AddObject(m, "Sender", (PyObject *)&SenderType) < 0) {
        Py_DECREF(&SenderType);
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
