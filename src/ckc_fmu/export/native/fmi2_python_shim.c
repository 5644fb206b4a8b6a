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
#include "python_shim_loader.h"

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
