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
 *      exactly as without the shim (when it is the FMU's Python version; another version is
 *      refused with fmi2Fatal naming both);
 *   2. otherwise dlopen()s the build-time libpython with RTLD_NOW | RTLD_GLOBAL, so that the
 *      interpreter's C extension modules (math, numpy, ...), which do not link libpython
 *      either, resolve their symbols; then initialises the interpreter from an isolated
 *      configuration naming the build-time executable (so a virtual environment is found
 *      through its pyvenv.cfg and its site-packages are on sys.path), ignoring PYTHON*
 *      environment variables of the host, adds the recorded site directories, and releases
 *      the GIL (pythonfmu takes it with PyGILState_Ensure on every call);
 *   3. dlopen()s pythonfmu's binary (local scope) and forwards every fmi2 function to it,
 *      returning the status the instance's Python side keeps (python_shim_loader.h): a
 *      failed initialization or step is fmi2Error, and so is every later call the FMI 2.0
 *      co-simulation state machine does not allow in its "error" state (section 4.2.4).
 *
 * Build-time configuration comes from a generated header, ckc_shim_config.h, defining
 *   CKC_LIBPYTHON      absolute path of the shared libpython
 *   CKC_LIBPYTHON_SONAME  its soname, tried through the default search if the path is gone
 *   CKC_EXECUTABLE     the interpreter's sys.executable (UTF-8)
 *   CKC_SITE_DIRS      a NULL-terminated list of site directories (UTF-8)
 * Compiled with the Python headers of that interpreter (for the PyConfig layout) but not
 * linked against libpython: every Python function is looked up with dlsym. With CKC_STANDALONE
 * (ckc_fmu.export.standalone) step 2 starts the FMU's own runtime instead (python_shim_loader.h).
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
    ckc_instance *in;
    if (!f) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Fatal,
                              "logStatusFatal", "%s",
                              load_error[0] ? load_error : "fmi2Instantiate not found");
        else
            fprintf(stderr, "%s: %s\n", instanceName ? instanceName : "FMU", load_error);
        return NULL;
    }
    in = new_instance();
    if (!in) return NULL;
    WITH_CELL(in, in->real = f(instanceName, fmuType, guid, resourceLocation, functions, visible, loggingOn));
    if (!in->real) {
        free_instance_record(in);
        return NULL;
    }
    return in;
}

typedef fmi2Component C;
typedef const fmi2ValueReference *VR;
#define SELF ((const ckc_instance *)c)
#define REAL ckc_real(c)

EXPORT void fmi2FreeInstance(C c)
{
    typedef void (*F)(C);
    static F f = NULL;
    if (!c) return;
    if (!f) f = (F)real("fmi2FreeInstance");
    if (f) f(REAL);
    free_instance_record((ckc_instance *)c);
}

/* fmi2Reset builds a new Python instance: offer it the cell too */
EXPORT fmi2Status fmi2Reset(C c)
{
    typedef fmi2Status (*F)(C);
    static F f = NULL;
    fmi2Status s;
    if (!f) f = (F)real("fmi2Reset");
    if (!f || !c) return fmi2Error;
    WITH_CELL((ckc_instance *)c, s = f(REAL));
    return (fmi2Status)ckc_status(SELF, s, 0, 1);
}

/* allowed: 1 for the calls the FMI 2.0 co-simulation state machine allows in its "error"
 * state (FMI 2.0.4, section 4.2.4): Get*, the FMU state calls, SetDebugLogging, Reset,
 * FreeInstance, the directional and output derivatives. Every other call on an instance
 * that has stopped with an error returns fmi2Error (still forwarded, so that a refused step
 * logs the error again and fmi2Terminate still ends a robot session). */
FORWARD_INSTANCE(fmi2Status, fmi2SetDebugLogging, 1, (C c, fmi2Boolean on, size_t n, const fmi2String cat[]),
                 (REAL, on, n, cat))
FORWARD_INSTANCE(fmi2Status, fmi2SetupExperiment, 0,
                 (C c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0, fmi2Boolean stopDef, fmi2Real t1),
                 (REAL, tolDef, tol, t0, stopDef, t1))
FORWARD_INSTANCE(fmi2Status, fmi2EnterInitializationMode, 0, (C c), (REAL))
FORWARD_INSTANCE(fmi2Status, fmi2ExitInitializationMode, 0, (C c), (REAL))
FORWARD_INSTANCE(fmi2Status, fmi2Terminate, 0, (C c), (REAL))
FORWARD_INSTANCE(fmi2Status, fmi2GetReal, 1, (C c, VR vr, size_t n, fmi2Real v[]), (REAL, vr, n, v))
FORWARD_INSTANCE(fmi2Status, fmi2GetInteger, 1, (C c, VR vr, size_t n, fmi2Integer v[]), (REAL, vr, n, v))
FORWARD_INSTANCE(fmi2Status, fmi2GetBoolean, 1, (C c, VR vr, size_t n, fmi2Boolean v[]), (REAL, vr, n, v))
FORWARD_INSTANCE(fmi2Status, fmi2GetString, 1, (C c, VR vr, size_t n, fmi2String v[]), (REAL, vr, n, v))
FORWARD_INSTANCE(fmi2Status, fmi2SetReal, 0, (C c, VR vr, size_t n, const fmi2Real v[]), (REAL, vr, n, v))
FORWARD_INSTANCE(fmi2Status, fmi2SetInteger, 0, (C c, VR vr, size_t n, const fmi2Integer v[]), (REAL, vr, n, v))
FORWARD_INSTANCE(fmi2Status, fmi2SetBoolean, 0, (C c, VR vr, size_t n, const fmi2Boolean v[]), (REAL, vr, n, v))
FORWARD_INSTANCE(fmi2Status, fmi2SetString, 0, (C c, VR vr, size_t n, const fmi2String v[]), (REAL, vr, n, v))
FORWARD_INSTANCE(fmi2Status, fmi2GetFMUstate, 1, (C c, fmi2FMUstate *s), (REAL, s))
FORWARD_INSTANCE(fmi2Status, fmi2SetFMUstate, 1, (C c, fmi2FMUstate s), (REAL, s))
FORWARD_INSTANCE(fmi2Status, fmi2FreeFMUstate, 1, (C c, fmi2FMUstate *s), (REAL, s))
FORWARD_INSTANCE(fmi2Status, fmi2SerializedFMUstateSize, 1, (C c, fmi2FMUstate s, size_t *n), (REAL, s, n))
FORWARD_INSTANCE(fmi2Status, fmi2SerializeFMUstate, 1, (C c, fmi2FMUstate s, fmi2Byte b[], size_t n),
                 (REAL, s, b, n))
FORWARD_INSTANCE(fmi2Status, fmi2DeSerializeFMUstate, 1, (C c, const fmi2Byte b[], size_t n, fmi2FMUstate *s),
                 (REAL, b, n, s))
FORWARD_INSTANCE(fmi2Status, fmi2GetDirectionalDerivative, 1,
                 (C c, VR vu, size_t nu, VR vk, size_t nk, const fmi2Real dk[], fmi2Real du[]),
                 (REAL, vu, nu, vk, nk, dk, du))
FORWARD_INSTANCE(fmi2Status, fmi2SetRealInputDerivatives, 0,
                 (C c, VR vr, size_t n, const fmi2Integer order[], const fmi2Real v[]), (REAL, vr, n, order, v))
FORWARD_INSTANCE(fmi2Status, fmi2GetRealOutputDerivatives, 1,
                 (C c, VR vr, size_t n, const fmi2Integer order[], fmi2Real v[]), (REAL, vr, n, order, v))
/* a refused step is fmi2Error: none of ckc-fmu's step failures (an unreachable configuration,
 * a non-finite force, a lost robot link) is cured by a shorter step, which is what fmi2Discard
 * would invite the master to try */
FORWARD_INSTANCE(fmi2Status, fmi2DoStep, 0, (C c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior),
                 (REAL, t, h, noSetPrior))
FORWARD_INSTANCE(fmi2Status, fmi2CancelStep, 0, (C c), (REAL))
FORWARD_INSTANCE(fmi2Status, fmi2GetStatus, 0, (C c, const fmi2StatusKind k, fmi2Status *v), (REAL, k, v))
FORWARD_INSTANCE(fmi2Status, fmi2GetRealStatus, 0, (C c, const fmi2StatusKind k, fmi2Real *v), (REAL, k, v))
FORWARD_INSTANCE(fmi2Status, fmi2GetIntegerStatus, 0, (C c, const fmi2StatusKind k, fmi2Integer *v), (REAL, k, v))
FORWARD_INSTANCE(fmi2Status, fmi2GetBooleanStatus, 0, (C c, const fmi2StatusKind k, fmi2Boolean *v), (REAL, k, v))
FORWARD_INSTANCE(fmi2Status, fmi2GetStringStatus, 0, (C c, const fmi2StatusKind k, fmi2String *v), (REAL, k, v))
