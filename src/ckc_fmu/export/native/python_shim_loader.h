/*
 * python_shim_loader.h: the FMI-version-neutral part of the native-host shims
 * (fmi2_python_shim.c, fmi3_python_shim.c), included by each: find or start the build-time
 * Python interpreter, load the pythonfmu binary <modelIdentifier>_pythonfmu.so beside the
 * shim; the status cell of each instance, and FORWARD_INSTANCE, which passes a call on to
 * pythonfmu's binary and returns the instance's true status. See fmi2_python_shim.c for
 * the whole story; the configuration comes from the generated ckc_shim_config.h.
 *
 * Compiled with CKC_STANDALONE (ckc_fmu.export.standalone), the shim starts the FMU's own
 * Python runtime from the folder CKC_RUNTIME_DIR beside it instead of the build-time
 * interpreter. Either way a host that already runs Python keeps using it when it is the
 * FMU's Python version (major.minor), and is refused with a message naming both versions
 * when it is another.
 */
#ifndef CKC_PYTHON_SHIM_LOADER_H
#define CKC_PYTHON_SHIM_LOADER_H

#define _GNU_SOURCE
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ckc_shim_config.h"

#define EXPORT __attribute__((visibility("default")))

/* ---- loading ------------------------------------------------------------------------ */
static pthread_mutex_t load_lock = PTHREAD_MUTEX_INITIALIZER;
static void *real_lib = NULL;
static void (*real_finalize)(void) = NULL;
static char load_error[4096] = "";

static int fail(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(load_error, sizeof load_error, fmt, ap);
    va_end(ap);
    return -1;
}

/* directory of this shared object, with a trailing '/' */
static int own_directory(char *buf, size_t size, const char **own_path)
{
    Dl_info info;
    const char *slash;
    if (!dladdr((void *)&own_directory, &info) || !info.dli_fname)
        return fail("cannot find the path of the FMU binary (dladdr failed)");
    *own_path = info.dli_fname;
    slash = strrchr(info.dli_fname, '/');
    if (!slash) {
        if (size < 3) return fail("path buffer too small");
        strcpy(buf, "./");
        return 0;
    }
    if ((size_t)(slash - info.dli_fname) + 2 > size) return fail("FMU path too long");
    memcpy(buf, info.dli_fname, (size_t)(slash - info.dli_fname) + 1);
    buf[slash - info.dli_fname + 1] = '\0';
    return 0;
}

#define PYSYM(lib, name) __typeof__(&name) p_##name = (__typeof__(&name))dlsym(lib, #name); \
    if (!p_##name) return fail("libpython %s does not export %s", CKC_LIBPYTHON, #name)

/* the version "3.11" of the Python C API this shim and pythonfmu's binary were built for */
#define CKC_STR2(x) #x
#define CKC_STR(x) CKC_STR2(x)
#define CKC_PY_VERSION CKC_STR(PY_MAJOR_VERSION) "." CKC_STR(PY_MINOR_VERSION)

/* A host that already runs Python: usable only when it is the FMU's Python version (another
 * version's C API has another ABI: pythonfmu's binary would crash the host). */
static int check_host_python(void)
{
    const char *(*get_version)(void) = (const char *(*)(void))dlsym(RTLD_DEFAULT, "Py_GetVersion");
    const char *v = get_version ? get_version() : NULL;
    size_t n = strlen(CKC_PY_VERSION), len = 0;
    if (!v) return 0;
    if (!strncmp(v, CKC_PY_VERSION, n) && !(v[n] >= '0' && v[n] <= '9')) return 0;
    while (v[len] && v[len] != ' ') len++;
    return fail("this FMU runs Python %s code (built with Python %s), but the host process already "
                "runs Python %.*s, whose C API the FMU cannot use: load the FMU in a Python %s host "
                "or in a host without Python%s",
                CKC_PY_VERSION, PY_VERSION, (int)len, v, CKC_PY_VERSION,
#ifdef CKC_STANDALONE
                " (this standalone FMU then starts its own Python)"
#else
                " (the FMU then starts the Python it was built with)"
#endif
    );
}

#ifdef CKC_STANDALONE
/* ---- the FMU's own runtime (a standalone build, ckc_fmu.export.standalone) ---------------
 * Beside the shim: CKC_RUNTIME_DIR/ holds libpython, lib/python3X.zip (the standard-library
 * modules the FMU's code uses, compiled), lib/python3.X/lib-dynload/ (their extension
 * modules) and lib/deps/ (the shared libraries those need besides glibc, CKC_PRELOAD, loaded
 * here first so that the extension modules find them by soname). The interpreter is
 * started isolated: its home and module search path are these folders only; PYTHONPATH,
 * PYTHONHOME, the user site and site-packages play no part. */
static int runtime_path(char *buf, size_t size, const char *dir, const char *rel)
{
    if ((size_t)snprintf(buf, size, "%s%s%s%s", dir, CKC_RUNTIME_DIR, rel[0] ? "/" : "", rel) >= size)
        return fail("FMU path too long");
    return 0;
}

/* load the runtime's shared libraries (lib/deps) that the process does not have yet */
static int preload_deps(const char *dir)
{
    const char *const preload[] = CKC_PRELOAD;
    char path[4096];
    size_t i;
    for (i = 0; preload[i]; i++) {
        const char *soname = strrchr(preload[i], '/');
        soname = soname ? soname + 1 : preload[i];
        if (dlopen(soname, RTLD_NOW | RTLD_NOLOAD)) continue; /* the host has it already */
        if (runtime_path(path, sizeof path, dir, preload[i])) return -1;
        if (!dlopen(path, RTLD_NOW | RTLD_GLOBAL))
            return fail("this standalone FMU cannot load %s of its Python runtime: %s", path, dlerror());
    }
    return 0;
}

/* sys._ckc_standalone: the runtime folders of the standalone FMUs that share the interpreter the
 * first of them started */
#define CKC_MARKER "_ckc_standalone"

/* The process runs Python already. When it is the runtime another standalone FMU started (the
 * marker is set), this FMU's modules and libraries join it: its zip and lib-dynload go to the
 * end of sys.path (the first FMU's runtime may lack modules this one needs) and its lib/deps are
 * loaded. A Python host's sys.path is left alone: its own standard library serves. */
static int join_runtime(void)
{
    char dir[4096], path[4096];
    const char *own = NULL;
    const char *const search[] = CKC_SEARCH_PATH;
    PyGILState_STATE (*ensure)(void) = (PyGILState_STATE (*)(void))dlsym(RTLD_DEFAULT, "PyGILState_Ensure");
    void (*release)(PyGILState_STATE) = (void (*)(PyGILState_STATE))dlsym(RTLD_DEFAULT, "PyGILState_Release");
    PyObject *(*sys_get)(const char *) = (PyObject * (*)(const char *)) dlsym(RTLD_DEFAULT, "PySys_GetObject");
    PyObject *(*decode)(const char *) = (PyObject * (*)(const char *)) dlsym(RTLD_DEFAULT, "PyUnicode_DecodeFSDefault");
    int (*append)(PyObject *, PyObject *) = (int (*)(PyObject *, PyObject *))dlsym(RTLD_DEFAULT, "PyList_Append");
    int (*contains)(PyObject *, PyObject *) = (int (*)(PyObject *, PyObject *))dlsym(RTLD_DEFAULT, "PySequence_Contains");
    void (*decref)(PyObject *) = (void (*)(PyObject *))dlsym(RTLD_DEFAULT, "Py_DecRef");
    void (*clear)(void) = (void (*)(void))dlsym(RTLD_DEFAULT, "PyErr_Clear");
    PyGILState_STATE g;
    PyObject *marker, *sys_path, *s;
    int joined = 0;
    size_t i;
    if (!(ensure && release && sys_get && decode && append && contains && decref && clear)) return 0;
    if (own_directory(dir, sizeof dir, &own)) return -1;
    g = ensure();
    marker = sys_get(CKC_MARKER); /* borrowed */
    sys_path = sys_get("path");
    if (marker && sys_path) {
        joined = 1;
        for (i = 0; search[i]; i++) {
            if (runtime_path(path, sizeof path, dir, search[i])) break;
            s = decode(path);
            if (s && contains(sys_path, s) == 0) append(sys_path, s);
            if (s) decref(s);
        }
        if (!runtime_path(path, sizeof path, dir, "") && (s = decode(path)) != NULL) {
            if (contains(marker, s) == 0) append(marker, s);
            decref(s);
        }
    }
    clear();
    release(g);
    return joined ? preload_deps(dir) : 0;
}

static int start_own_python(void)
{
    char dir[4096], path[4096];
    const char *own = NULL;
    const char *const search[] = CKC_SEARCH_PATH;
    void *py;
    size_t i;
    PyStatus st;
    PyPreConfig pre;
    PyConfig config;

    if (own_directory(dir, sizeof dir, &own)) return -1;
    if (preload_deps(dir)) return -1;
    if (runtime_path(path, sizeof path, dir, CKC_LIBPYTHON_SONAME)) return -1;
    py = dlopen(path, RTLD_NOW | RTLD_GLOBAL);
    if (!py)
        return fail("this standalone FMU cannot load its own Python runtime %s: %s", path, dlerror());
    {
        PYSYM(py, Py_IsInitialized);
        PYSYM(py, PyPreConfig_InitIsolatedConfig);
        PYSYM(py, Py_PreInitialize);
        PYSYM(py, PyConfig_InitIsolatedConfig);
        PYSYM(py, PyConfig_SetBytesString);
        PYSYM(py, PyWideStringList_Append);
        PYSYM(py, Py_DecodeLocale);
        PYSYM(py, PyMem_RawFree);
        PYSYM(py, Py_InitializeFromConfig);
        PYSYM(py, PyConfig_Clear);
        PYSYM(py, PyStatus_Exception);
        PYSYM(py, PyEval_SaveThread);
        PYSYM(py, PyList_New);
        PYSYM(py, PySys_SetObject);
        PYSYM(py, PyUnicode_DecodeFSDefault);
        PYSYM(py, PyList_Append);
        PYSYM(py, Py_DecRef);
        PYSYM(py, PyErr_Clear);
        if (p_Py_IsInitialized()) return 0;

        p_PyPreConfig_InitIsolatedConfig(&pre);
        pre.utf8_mode = 1; /* UTF-8 whatever the host's locale (no locale-specific codecs needed) */
        st = p_Py_PreInitialize(&pre);
        if (p_PyStatus_Exception(st))
            return fail("cannot pre-initialize the FMU's Python runtime: %s", st.err_msg ? st.err_msg : "?");

        p_PyConfig_InitIsolatedConfig(&config);
        config.install_signal_handlers = 0; /* the host owns SIGINT */
        config.site_import = 0;             /* no site-packages: the FMU carries what it imports */
        config.user_site_directory = 0;
        config.write_bytecode = 0;          /* never write into the unzipped FMU */
        config.pathconfig_warnings = 0;
        config.use_frozen_modules = 1;
        config.module_search_paths_set = 1;
        if (runtime_path(path, sizeof path, dir, "")) return -1;
        st = p_PyConfig_SetBytesString(&config, &config.home, path);
        if (!p_PyStatus_Exception(st)) {
            if (runtime_path(path, sizeof path, dir, "bin/python" CKC_PY_VERSION)) return -1;
            st = p_PyConfig_SetBytesString(&config, &config.program_name, path);
        }
        for (i = 0; search[i] && !p_PyStatus_Exception(st); i++) {
            wchar_t *w;
            if (runtime_path(path, sizeof path, dir, search[i])) {
                p_PyConfig_Clear(&config);
                return -1;
            }
            w = p_Py_DecodeLocale(path, NULL);
            if (!w) {
                p_PyConfig_Clear(&config);
                return fail("cannot decode the path %s", path);
            }
            st = p_PyWideStringList_Append(&config.module_search_paths, w);
            p_PyMem_RawFree(w);
        }
        if (p_PyStatus_Exception(st)) {
            p_PyConfig_Clear(&config);
            return fail("cannot configure the FMU's Python runtime: %s", st.err_msg ? st.err_msg : "?");
        }
        st = p_Py_InitializeFromConfig(&config);
        p_PyConfig_Clear(&config);
        if (p_PyStatus_Exception(st))
            return fail("cannot start the FMU's Python runtime in %s%s: %s", dir, CKC_RUNTIME_DIR,
                        st.err_msg ? st.err_msg : "unknown error");
        {   /* the marker: other standalone FMUs loaded later join this runtime (join_runtime) */
            PyObject *marker = p_PyList_New(0), *s;
            if (marker && !runtime_path(path, sizeof path, dir, "") &&
                (s = p_PyUnicode_DecodeFSDefault(path)) != NULL) {
                p_PyList_Append(marker, s);
                p_Py_DecRef(s);
            }
            if (marker) {
                p_PySys_SetObject(CKC_MARKER, marker);
                p_Py_DecRef(marker);
            }
            p_PyErr_Clear();
        }
        p_PyEval_SaveThread(); /* pythonfmu takes the GIL per call */
    }
    return 0;
}
#endif

#ifndef CKC_STANDALONE
/* ---- the build-time interpreter (a plain build) ---------------------------------------- */
static int start_build_python(void)
{
    void *py;
    PyStatus st;
    PyConfig config;
    const char *const site_dirs[] = CKC_SITE_DIRS;
    size_t i;

    py = dlopen(CKC_LIBPYTHON, RTLD_NOW | RTLD_GLOBAL);
    if (!py) py = dlopen(CKC_LIBPYTHON_SONAME, RTLD_NOW | RTLD_GLOBAL);
    if (!py)
        return fail("this FMU runs Python code and needs the Python interpreter it was built with "
                    "(%s, libpython %s), which could not be loaded: %s",
                    CKC_EXECUTABLE, CKC_LIBPYTHON, dlerror());
    {
        PYSYM(py, Py_IsInitialized);
        PYSYM(py, PyConfig_InitIsolatedConfig);
        PYSYM(py, PyConfig_SetBytesString);
        PYSYM(py, Py_InitializeFromConfig);
        PYSYM(py, PyConfig_Clear);
        PYSYM(py, PyStatus_Exception);
        PYSYM(py, PyRun_SimpleString);
        PYSYM(py, PyEval_SaveThread);
        if (p_Py_IsInitialized()) return 0;

        p_PyConfig_InitIsolatedConfig(&config);
        config.install_signal_handlers = 0; /* the host owns SIGINT */
        config.site_import = 1;
        st = p_PyConfig_SetBytesString(&config, &config.program_name, CKC_EXECUTABLE);
        if (!p_PyStatus_Exception(st))
            st = p_PyConfig_SetBytesString(&config, &config.executable, CKC_EXECUTABLE);
        if (p_PyStatus_Exception(st)) {
            p_PyConfig_Clear(&config);
            return fail("cannot configure the Python interpreter: %s",
                        st.err_msg ? st.err_msg : "unknown error");
        }
        st = p_Py_InitializeFromConfig(&config);
        p_PyConfig_Clear(&config);
        if (p_PyStatus_Exception(st))
            return fail("cannot start the Python interpreter %s: %s", CKC_EXECUTABLE,
                        st.err_msg ? st.err_msg : "unknown error");
        for (i = 0; site_dirs[i]; i++) {
            /* the directories are written by the builder as Python string literals */
            char code[8192];
            snprintf(code, sizeof code,
                     "import os as _o, site as _s, sys as _y\n"
                     "if _o.path.isdir(%s) and %s not in _y.path: _s.addsitedir(%s)\n"
                     "del _o, _s, _y\n",
                     site_dirs[i], site_dirs[i], site_dirs[i]);
            p_PyRun_SimpleString(code);
        }
        p_PyEval_SaveThread(); /* pythonfmu takes the GIL per call */
    }
    return 0;
}
#endif

static int start_python(void)
{
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized")) {
        /* the host is a Python process (or already loaded libpython globally): use it, if it
         * is the FMU's Python version */
#ifdef CKC_STANDALONE
        return check_host_python() || join_runtime();
#else
        return check_host_python();
#endif
    }
#ifdef CKC_STANDALONE
    return start_own_python();
#else
    return start_build_python();
#endif
}

static void finalize_real(void)
{
    if (real_finalize) real_finalize();
}

static int load_real(void)
{
    char path[4096];
    const char *own = NULL;
    size_t n;
    const char *base, *dot;
    if (own_directory(path, sizeof path, &own)) return -1;
    base = strrchr(own, '/');
    base = base ? base + 1 : own;
    dot = strrchr(base, '.');
    n = dot ? (size_t)(dot - base) : strlen(base);
    if (strlen(path) + n + sizeof "_pythonfmu.so" > sizeof path) return fail("FMU path too long");
    strncat(path, base, n);
    strcat(path, "_pythonfmu.so");
    real_lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!real_lib) return fail("cannot load the pythonfmu binary %s: %s", path, dlerror());
    /* pythonfmu 0.7 releases its interpreter state twice at process exit: the destructor of
     * a static shared_ptr and then the library destructor finalizePythonInterpreter(), which
     * resets the already destroyed pointer (a use after free that corrupts the heap and can
     * abort the host in a later exit handler). Calling finalizePythonInterpreter() from an
     * exit handler registered now, after pythonfmu's static constructors, runs it first: it
     * clears the pointer, and both later releases find nothing to do. */
    real_finalize = (void (*)(void))dlsym(real_lib, "finalizePythonInterpreter");
    if (real_finalize) atexit(finalize_real);
    return 0;
}

static int ensure_loaded(void)
{
    int rc = 0;
    pthread_mutex_lock(&load_lock);
    if (!real_lib && !load_error[0]) {
        if (start_python() || load_real()) rc = -1;
    } else if (!real_lib) {
        rc = -1;
    }
    pthread_mutex_unlock(&load_lock);
    return rc;
}

static void *real(const char *name)
{
    if (!real_lib && ensure_loaded()) return NULL;
    return dlsym(real_lib, name);
}

/* ---- the instance's status, kept by the Python side -----------------------------------
 * pythonfmu 0.7 cannot return fmi2Error from a step (a refused step is fmi2Discard) nor from
 * ExitInitializationMode (a failed initialization returns fmi2OK), so the shim, which is in
 * every call path of every host, returns the truth itself. Each instance the shim creates
 * gets a status cell, a Python bytearray(1) owned by the shim: the ckc-fmu glue
 * (fmu_table.TableLogic) writes 0 into it while the instance has no error and, each time an
 * error stops it, a new value 1..255 (a generation: an error that arises during a call is
 * told from one that was there before it, also across a restored FMU state). The cell
 * reaches the Python instance through the dictionary sys._ckc_fmu_status_cells, under the
 * calling thread's identifier, while pythonfmu constructs that instance (in Instantiate and again in Reset, which builds a new
 * Python instance); the shim withdraws it right after. After each forwarded call the shim
 * reads the cell's byte: no log text is parsed, and no Python code runs on the hot path.
 * A pythonfmu FMU whose Python code never takes the cell behaves exactly as without it. */
#define CKC_STATUS_CELLS "_ckc_fmu_status_cells"
#define CKC_ERROR 3 /* fmi2Error and fmi3Error */

typedef struct {
    void *real;              /* pythonfmu's instance */
    PyObject *cell;          /* the status cell (NULL without a usable Python C API) */
    const volatile unsigned char *flag;  /* its byte: 0 no error, else the error's generation */
} ckc_instance;

static struct {
    int tried, ok;
    PyGILState_STATE (*gil_ensure)(void);
    void (*gil_release)(PyGILState_STATE);
    PyObject *(*sys_get)(const char *);
    int (*sys_set)(const char *, PyObject *);
    PyObject *(*dict_new)(void);
    int (*dict_set)(PyObject *, PyObject *, PyObject *);
    int (*dict_del)(PyObject *, PyObject *);
    PyObject *(*long_from)(unsigned long);
    unsigned long (*thread_id)(void);
    PyObject *(*bytes_new)(const char *, Py_ssize_t);
    char *(*bytes_buffer)(PyObject *);
    void (*decref)(PyObject *);
    void (*err_clear)(void);
    int (*finalizing)(void);
    int (*initialized)(void);
} pyapi;

#define PYAPI(field, name) (pyapi.field = (__typeof__(pyapi.field))dlsym(RTLD_DEFAULT, name)) != NULL

/* the Python C API of the process (the host's, or the one start_python loaded globally) */
static int python_api(void)
{
    pthread_mutex_lock(&load_lock);
    if (!pyapi.tried) {
        pyapi.tried = 1;
        pyapi.ok = PYAPI(gil_ensure, "PyGILState_Ensure") && PYAPI(gil_release, "PyGILState_Release") &&
                   PYAPI(sys_get, "PySys_GetObject") && PYAPI(sys_set, "PySys_SetObject") &&
                   PYAPI(dict_new, "PyDict_New") && PYAPI(dict_set, "PyDict_SetItem") &&
                   PYAPI(dict_del, "PyDict_DelItem") && PYAPI(long_from, "PyLong_FromUnsignedLong") &&
                   PYAPI(thread_id, "PyThread_get_thread_ident") &&
                   PYAPI(bytes_new, "PyByteArray_FromStringAndSize") &&
                   PYAPI(bytes_buffer, "PyByteArray_AsString") && PYAPI(decref, "Py_DecRef") &&
                   PYAPI(err_clear, "PyErr_Clear") && PYAPI(initialized, "Py_IsInitialized");
        if (!(PYAPI(finalizing, "Py_IsFinalizing"))) PYAPI(finalizing, "_Py_IsFinalizing");
    }
    pthread_mutex_unlock(&load_lock);
    return pyapi.ok;
}

/* offer cell to the Python instance constructed next on this thread (NULL: withdraw the offer) */
static void offer_cell(PyObject *cell)
{
    PyGILState_STATE g = pyapi.gil_ensure();
    PyObject *cells = pyapi.sys_get(CKC_STATUS_CELLS); /* borrowed */
    PyObject *key;
    if (!cells && cell) {
        PyObject *d = pyapi.dict_new();
        if (d) {
            if (pyapi.sys_set(CKC_STATUS_CELLS, d)) pyapi.err_clear();
            pyapi.decref(d);
        }
        cells = pyapi.sys_get(CKC_STATUS_CELLS);
    }
    key = cells ? pyapi.long_from(pyapi.thread_id()) : NULL;
    if (key) {
        if (cell ? pyapi.dict_set(cells, key, cell) : pyapi.dict_del(cells, key)) pyapi.err_clear();
        pyapi.decref(key);
    }
    pyapi.err_clear();
    pyapi.gil_release(g);
}

/* a new instance record with its status cell (the cell is NULL without the Python C API) */
static ckc_instance *new_instance(void)
{
    ckc_instance *in = (ckc_instance *)calloc(1, sizeof *in);
    if (in && python_api()) {
        PyGILState_STATE g = pyapi.gil_ensure();
        in->cell = pyapi.bytes_new("\0", 1);
        in->flag = in->cell ? (const volatile unsigned char *)pyapi.bytes_buffer(in->cell) : NULL;
        if (!in->flag && in->cell) {
            pyapi.decref(in->cell);
            in->cell = NULL;
        }
        pyapi.err_clear();
        pyapi.gil_release(g);
    }
    return in;
}

static void free_instance_record(ckc_instance *in)
{
    if (!in) return;
    /* (an instance freed after the interpreter ended leaves its cell to it) */
    if (in->cell && pyapi.initialized() && !(pyapi.finalizing && pyapi.finalizing())) {
        PyGILState_STATE g = pyapi.gil_ensure();
        pyapi.decref(in->cell);
        pyapi.gil_release(g);
    }
    free(in);
}

static void *ckc_real(void *c) { return c ? ((ckc_instance *)c)->real : NULL; }

/* the instance's error generation: 0 while it has no error (its Python side says so) */
static int ckc_failed(const ckc_instance *in)
{
    return in && in->flag ? (int)__atomic_load_n(in->flag, __ATOMIC_ACQUIRE) : 0;
}

/* the status a call returns: pythonfmu's, but at least fmi2Error/fmi3Error when an error
 * stopped the instance during the call (the generation changed), or had stopped it before
 * and the standard does not allow the call in that state (allowed = 0); `before` is the
 * generation before the call */
static int ckc_status(const ckc_instance *in, int status, int before, int allowed)
{
    int now = ckc_failed(in);
    if (!now || (now == before && allowed)) return status;
    return status > CKC_ERROR ? status : CKC_ERROR;
}

/* a call on an instance: forwarded with pythonfmu's instance (REAL), the status corrected by
 * the instance's status cell (SELF); REAL and SELF are defined by the including shim */
#define FORWARD_INSTANCE(ret, name, allowed, params, args)         \
    EXPORT ret name params                                          \
    {                                                               \
        typedef ret (*F) params;                                    \
        static F f = NULL;                                          \
        int before = ckc_failed(SELF);                              \
        if (!f) f = (F)real(#name);                                 \
        if (!f) return (ret)CKC_ERROR;                              \
        return (ret)ckc_status(SELF, (int)f args, before, allowed); \
    }

/* instantiate (or reset): offer a status cell to the Python instance pythonfmu constructs */
#define WITH_CELL(in, call)                                         \
    do {                                                            \
        if ((in)->cell) offer_cell((in)->cell);                     \
        call;                                                       \
        if ((in)->cell) offer_cell(NULL);                           \
    } while (0)

#endif
