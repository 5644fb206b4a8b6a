/*
 * python_shim_loader.h: the FMI-version-neutral part of the native-host shims
 * (fmi2_python_shim.c, fmi3_python_shim.c), included by each: find or start the build-time
 * Python interpreter, load the pythonfmu binary <modelIdentifier>_pythonfmu.so beside the
 * shim, and the FORWARD macros that pass a call on to it. See fmi2_python_shim.c for the
 * whole story; the configuration comes from the generated ckc_shim_config.h.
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

static int start_python(void)
{
    void *py;
    PyStatus st;
    PyConfig config;
    const char *const site_dirs[] = CKC_SITE_DIRS;
    size_t i;

    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized")) {
        /* the host is a Python process (or already loaded libpython globally): use it */
        return 0;
    }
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

/* every other function: look it up in pythonfmu's binary and call it with the same args */
#define FORWARD(ret, name, params, args, fallback)                 \
    EXPORT ret name params                                          \
    {                                                               \
        typedef ret (*F) params;                                    \
        static F f = NULL;                                          \
        if (!f) f = (F)real(#name);                                 \
        if (!f) return fallback;                                    \
        return f args;                                              \
    }
#define FORWARD_VOID(name, params, args)                            \
    EXPORT void name params                                         \
    {                                                               \
        typedef void (*F) params;                                   \
        static F f = NULL;                                          \
        if (!f) f = (F)real(#name);                                 \
        if (f) f args;                                              \
    }

#endif
