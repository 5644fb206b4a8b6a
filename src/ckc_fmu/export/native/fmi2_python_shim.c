/*
 * fmi2_python_shim.c: makes a pythonfmu FMU loadable by a host that is not a Python process.
 *
 * pythonfmu's binary calls the Python C API but does not link libpython: inside a Python
 * process the symbols are already there, anywhere else dlopen() fails with
 * "undefined symbol: _Py_NoneStruct". This shim becomes the FMU's
 * binaries/linux64/<modelIdentifier>.so; pythonfmu's binary is kept beside it as
 * <modelIdentifier>_pythonfmu.so. On the first fmi2Instantiate the shim
 *
 *   1. looks for the Python C API in the process (Py_IsInitialized in the global scope). If
 *      the host is itself a Python process, nothing is loaded: the host's interpreter is used,
 *      exactly as without the shim;
 *   2. otherwise dlopen()s the build-time libpython with RTLD_NOW | RTLD_GLOBAL, so that the
 *      interpreter's C extension modules (math, numpy, ...), which do not link libpython
 *      either, resolve their symbols; then initialises the interpreter from an isolated
 *      configuration naming the build-time executable (so a virtual environment is found
 *      through its pyvenv.cfg and its site-packages are on sys.path), ignoring PYTHON*
 *      environment variables of the host, adds the recorded site directories, and releases
 *      the GIL (pythonfmu takes it with PyGILState_Ensure on every call);
 *   3. dlopen()s pythonfmu's binary (local scope) and forwards every fmi2 function to it.
 *
 * Build-time configuration comes from a generated header, ckc_shim_config.h, defining
 *   CKC_LIBPYTHON      absolute path of the shared libpython
 *   CKC_LIBPYTHON_SONAME  its soname, tried through the default search if the path is gone
 *   CKC_EXECUTABLE     the interpreter's sys.executable (UTF-8)
 *   CKC_SITE_DIRS      a NULL-terminated list of site directories (UTF-8)
 * Compiled with the Python headers of that interpreter (for the PyConfig layout) but not
 * linked against libpython: every Python function is looked up with dlsym.
 */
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

/* ---- FMI 2.0 types (from the standard, section 2.1) -------------------------------- */
typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String,
                                   fmi2String, ...);
typedef struct {
    fmi2CallbackLogger logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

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

/* ---- the FMI 2.0 interface ---------------------------------------------------------- */
EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String guid,
                                     fmi2String resourceLocation,
                                     const fmi2CallbackFunctions *functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn)
{
    typedef fmi2Component (*F)(fmi2String, fmi2Type, fmi2String, fmi2String,
                               const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
    F f = (F)real("fmi2Instantiate");
    if (!f) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Fatal,
                              "logStatusFatal", "%s",
                              load_error[0] ? load_error : "fmi2Instantiate not found");
        else
            fprintf(stderr, "%s: %s\n", instanceName ? instanceName : "FMU", load_error);
        return NULL;
    }
    return f(instanceName, fmuType, guid, resourceLocation, functions, visible, loggingOn);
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

typedef fmi2Component C;
typedef const fmi2ValueReference *VR;

FORWARD_VOID(fmi2FreeInstance, (C c), (c))
FORWARD(fmi2Status, fmi2SetDebugLogging, (C c, fmi2Boolean on, size_t n, const fmi2String cat[]),
        (c, on, n, cat), fmi2Error)
FORWARD(fmi2Status, fmi2SetupExperiment,
        (C c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0, fmi2Boolean stopDef, fmi2Real t1),
        (c, tolDef, tol, t0, stopDef, t1), fmi2Error)
FORWARD(fmi2Status, fmi2EnterInitializationMode, (C c), (c), fmi2Error)
FORWARD(fmi2Status, fmi2ExitInitializationMode, (C c), (c), fmi2Error)
FORWARD(fmi2Status, fmi2Terminate, (C c), (c), fmi2Error)
FORWARD(fmi2Status, fmi2Reset, (C c), (c), fmi2Error)
FORWARD(fmi2Status, fmi2GetReal, (C c, VR vr, size_t n, fmi2Real v[]), (c, vr, n, v), fmi2Error)
FORWARD(fmi2Status, fmi2GetInteger, (C c, VR vr, size_t n, fmi2Integer v[]), (c, vr, n, v), fmi2Error)
FORWARD(fmi2Status, fmi2GetBoolean, (C c, VR vr, size_t n, fmi2Boolean v[]), (c, vr, n, v), fmi2Error)
FORWARD(fmi2Status, fmi2GetString, (C c, VR vr, size_t n, fmi2String v[]), (c, vr, n, v), fmi2Error)
FORWARD(fmi2Status, fmi2SetReal, (C c, VR vr, size_t n, const fmi2Real v[]), (c, vr, n, v), fmi2Error)
FORWARD(fmi2Status, fmi2SetInteger, (C c, VR vr, size_t n, const fmi2Integer v[]), (c, vr, n, v),
        fmi2Error)
FORWARD(fmi2Status, fmi2SetBoolean, (C c, VR vr, size_t n, const fmi2Boolean v[]), (c, vr, n, v),
        fmi2Error)
FORWARD(fmi2Status, fmi2SetString, (C c, VR vr, size_t n, const fmi2String v[]), (c, vr, n, v),
        fmi2Error)
FORWARD(fmi2Status, fmi2GetFMUstate, (C c, fmi2FMUstate *s), (c, s), fmi2Error)
FORWARD(fmi2Status, fmi2SetFMUstate, (C c, fmi2FMUstate s), (c, s), fmi2Error)
FORWARD(fmi2Status, fmi2FreeFMUstate, (C c, fmi2FMUstate *s), (c, s), fmi2Error)
FORWARD(fmi2Status, fmi2SerializedFMUstateSize, (C c, fmi2FMUstate s, size_t *n), (c, s, n), fmi2Error)
FORWARD(fmi2Status, fmi2SerializeFMUstate, (C c, fmi2FMUstate s, fmi2Byte b[], size_t n),
        (c, s, b, n), fmi2Error)
FORWARD(fmi2Status, fmi2DeSerializeFMUstate, (C c, const fmi2Byte b[], size_t n, fmi2FMUstate *s),
        (c, b, n, s), fmi2Error)
FORWARD(fmi2Status, fmi2GetDirectionalDerivative,
        (C c, VR vu, size_t nu, VR vk, size_t nk, const fmi2Real dk[], fmi2Real du[]),
        (c, vu, nu, vk, nk, dk, du), fmi2Error)
FORWARD(fmi2Status, fmi2SetRealInputDerivatives,
        (C c, VR vr, size_t n, const fmi2Integer order[], const fmi2Real v[]), (c, vr, n, order, v),
        fmi2Error)
FORWARD(fmi2Status, fmi2GetRealOutputDerivatives,
        (C c, VR vr, size_t n, const fmi2Integer order[], fmi2Real v[]), (c, vr, n, order, v),
        fmi2Error)
FORWARD(fmi2Status, fmi2DoStep, (C c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior), (c, t, h, noSetPrior),
        fmi2Error)
FORWARD(fmi2Status, fmi2CancelStep, (C c), (c), fmi2Error)
FORWARD(fmi2Status, fmi2GetStatus, (C c, const fmi2StatusKind k, fmi2Status *v), (c, k, v), fmi2Error)
FORWARD(fmi2Status, fmi2GetRealStatus, (C c, const fmi2StatusKind k, fmi2Real *v), (c, k, v), fmi2Error)
FORWARD(fmi2Status, fmi2GetIntegerStatus, (C c, const fmi2StatusKind k, fmi2Integer *v), (c, k, v),
        fmi2Error)
FORWARD(fmi2Status, fmi2GetBooleanStatus, (C c, const fmi2StatusKind k, fmi2Boolean *v), (c, k, v),
        fmi2Error)
FORWARD(fmi2Status, fmi2GetStringStatus, (C c, const fmi2StatusKind k, fmi2String *v), (c, k, v),
        fmi2Error)
