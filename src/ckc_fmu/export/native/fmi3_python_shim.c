/*
 * fmi3_python_shim.c: makes a pythonfmu3 FMU (FMI 3.0) loadable by a host that is not a
 * Python process; the FMI 3.0 counterpart of fmi2_python_shim.c, with the same loader
 * (python_shim_loader.h): on the first fmi3Instantiate* it starts (or finds) the build-time
 * interpreter, loads pythonfmu3's binary <modelIdentifier>_pythonfmu.so beside it and
 * forwards every fmi3 function to it, returning the status the instance's Python side keeps
 * (python_shim_loader.h): a failed initialization or step is fmi3Error, which puts the FMU in
 * state Terminated (FMI 3.0, section 2.3.1), and every later call that state and the super
 * state FMU State Settable do not allow returns fmi3Error too.
 *
 * The FMI 3.0 types and signatures are written here from the standard (section 2.2) so that
 * the shim needs no FMI headers.
 */
#include "python_shim_loader.h"

#include <stdbool.h>
#include <stdint.h>

/* ---- FMI 3.0 types -------------------------------------------------------------------- */
typedef void *fmi3Instance;
typedef void *fmi3InstanceEnvironment;
typedef void *fmi3FMUState;
typedef uint32_t fmi3ValueReference;
typedef float fmi3Float32;
typedef double fmi3Float64;
typedef int8_t fmi3Int8;
typedef uint8_t fmi3UInt8;
typedef int16_t fmi3Int16;
typedef uint16_t fmi3UInt16;
typedef int32_t fmi3Int32;
typedef uint32_t fmi3UInt32;
typedef int64_t fmi3Int64;
typedef uint64_t fmi3UInt64;
typedef bool fmi3Boolean;
typedef const char *fmi3String;
typedef uint8_t fmi3Byte;
typedef const fmi3Byte *fmi3Binary;
typedef bool fmi3Clock;
typedef enum { fmi3OK, fmi3Warning, fmi3Discard, fmi3Error, fmi3Fatal } fmi3Status;
typedef enum { fmi3Independent, fmi3Constant, fmi3Fixed, fmi3Tunable, fmi3Discrete, fmi3Dependent }
    fmi3DependencyKind;
typedef enum { fmi3IntervalNotYetKnown, fmi3IntervalUnchanged, fmi3IntervalChanged } fmi3IntervalQualifier;
typedef void (*fmi3LogMessageCallback)(fmi3InstanceEnvironment, fmi3Status, fmi3String, fmi3String);
typedef void (*fmi3IntermediateUpdateCallback)(fmi3InstanceEnvironment, fmi3Float64, fmi3Boolean, fmi3Boolean,
                                               fmi3Boolean, fmi3Boolean, fmi3Boolean, fmi3Boolean *,
                                               fmi3Float64 *);
typedef void (*fmi3ClockUpdateCallback)(fmi3InstanceEnvironment);
typedef void (*fmi3LockPreemptionCallback)(void);
typedef void (*fmi3UnlockPreemptionCallback)(void);

typedef fmi3Instance I;
typedef const fmi3ValueReference *VR;

/* ---- instantiation: a loading failure goes to the host's logger ----------------------- */
EXPORT const char *fmi3GetVersion(void) { return "3.0"; }

static void *real_or_log(const char *name, fmi3String instanceName, fmi3InstanceEnvironment env,
                         fmi3LogMessageCallback log)
{
    void *f = real(name);
    if (!f) {
        if (log)
            log(env, fmi3Fatal, "logStatusFatal", load_error[0] ? load_error : "function not found");
        else
            fprintf(stderr, "%s: %s\n", instanceName ? instanceName : "FMU", load_error);
    }
    return f;
}

/* the shim's instance record, or NULL (and nothing kept) when pythonfmu3 returned none */
static fmi3Instance wrapped(ckc_instance *in)
{
    if (in->real) return in;
    free_instance_record(in);
    return NULL;
}

EXPORT fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible, fmi3Boolean loggingOn,
    fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed, VR required, size_t nRequired,
    fmi3InstanceEnvironment env, fmi3LogMessageCallback log, fmi3IntermediateUpdateCallback update)
{
    typedef fmi3Instance (*F)(fmi3String, fmi3String, fmi3String, fmi3Boolean, fmi3Boolean, fmi3Boolean,
                              fmi3Boolean, VR, size_t, fmi3InstanceEnvironment, fmi3LogMessageCallback,
                              fmi3IntermediateUpdateCallback);
    F f = (F)real_or_log("fmi3InstantiateCoSimulation", name, env, log);
    ckc_instance *in = f ? new_instance() : NULL;
    if (!in) return NULL;
    WITH_CELL(in, in->real = f(name, token, resources, visible, loggingOn, eventModeUsed, earlyReturnAllowed,
                               required, nRequired, env, log, update));
    return wrapped(in);
}

EXPORT fmi3Instance fmi3InstantiateModelExchange(
    fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible, fmi3Boolean loggingOn,
    fmi3InstanceEnvironment env, fmi3LogMessageCallback log)
{
    typedef fmi3Instance (*F)(fmi3String, fmi3String, fmi3String, fmi3Boolean, fmi3Boolean,
                              fmi3InstanceEnvironment, fmi3LogMessageCallback);
    F f = (F)real_or_log("fmi3InstantiateModelExchange", name, env, log);
    ckc_instance *in = f ? new_instance() : NULL;
    if (!in) return NULL;
    WITH_CELL(in, in->real = f(name, token, resources, visible, loggingOn, env, log));
    return wrapped(in);
}

EXPORT fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible, fmi3Boolean loggingOn,
    fmi3InstanceEnvironment env, fmi3LogMessageCallback log, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lock, fmi3UnlockPreemptionCallback unlock)
{
    typedef fmi3Instance (*F)(fmi3String, fmi3String, fmi3String, fmi3Boolean, fmi3Boolean,
                              fmi3InstanceEnvironment, fmi3LogMessageCallback, fmi3ClockUpdateCallback,
                              fmi3LockPreemptionCallback, fmi3UnlockPreemptionCallback);
    F f = (F)real_or_log("fmi3InstantiateScheduledExecution", name, env, log);
    ckc_instance *in = f ? new_instance() : NULL;
    if (!in) return NULL;
    WITH_CELL(in, in->real = f(name, token, resources, visible, loggingOn, env, log, clockUpdate, lock, unlock));
    return wrapped(in);
}

/* ---- every other function, forwarded ---------------------------------------------------- */
#define SELF ((const ckc_instance *)i)
#define REAL ckc_real(i)
/* ALLOWED (1) marks the calls FMI 3.0 allows in state Terminated, which an fmi3Error return
 * enters (section 2.3.1), and in its super state FMU State Settable: fmi3Get{VariableType},
 * the derivatives and (model exchange) the continuous states, event indicators and nominals,
 * the FMU state calls, SetDebugLogging, Reset, FreeInstance. Every other call on an instance
 * that has stopped with an error returns fmi3Error ("a function call not allowed in the
 * current state", section 2.2.3), still forwarded (a refused step logs the error again,
 * fmi3Terminate still ends a robot session). */
#define ALLOWED 1
#define REFUSED 0
#define FORWARD3(name, allowed, params, args) FORWARD_INSTANCE(fmi3Status, name, allowed, params, args)
#define MODE(name) FORWARD3(name, REFUSED, (I i), (REAL))
#define GETSET(T, Name)                                                                                   \
    FORWARD3(fmi3Get##Name, ALLOWED, (I i, VR vr, size_t nvr, T v[], size_t nv), (REAL, vr, nvr, v, nv))  \
    FORWARD3(fmi3Set##Name, REFUSED, (I i, VR vr, size_t nvr, const T v[], size_t nv), (REAL, vr, nvr, v, nv))

EXPORT void fmi3FreeInstance(I i)
{
    typedef void (*F)(I);
    static F f = NULL;
    if (!i) return;
    if (!f) f = (F)real("fmi3FreeInstance");
    if (f) f(REAL);
    free_instance_record((ckc_instance *)i);
}

/* fmi3Reset builds a new Python instance: offer it the cell too */
EXPORT fmi3Status fmi3Reset(I i)
{
    typedef fmi3Status (*F)(I);
    static F f = NULL;
    fmi3Status s;
    if (!f) f = (F)real("fmi3Reset");
    if (!f || !i) return fmi3Error;
    WITH_CELL((ckc_instance *)i, s = f(REAL));
    return (fmi3Status)ckc_status(SELF, s, 0, ALLOWED);
}

FORWARD3(fmi3SetDebugLogging, ALLOWED, (I i, fmi3Boolean on, size_t n, const fmi3String cat[]), (REAL, on, n, cat))
FORWARD3(fmi3EnterInitializationMode, REFUSED,
         (I i, fmi3Boolean tolDef, fmi3Float64 tol, fmi3Float64 t0, fmi3Boolean stopDef, fmi3Float64 t1),
         (REAL, tolDef, tol, t0, stopDef, t1))
MODE(fmi3ExitInitializationMode)
MODE(fmi3EnterEventMode)
MODE(fmi3Terminate)
MODE(fmi3EnterConfigurationMode)
MODE(fmi3ExitConfigurationMode)
MODE(fmi3EvaluateDiscreteStates)
MODE(fmi3EnterContinuousTimeMode)
MODE(fmi3EnterStepMode)

GETSET(fmi3Float32, Float32)
GETSET(fmi3Float64, Float64)
GETSET(fmi3Int8, Int8)
GETSET(fmi3UInt8, UInt8)
GETSET(fmi3Int16, Int16)
GETSET(fmi3UInt16, UInt16)
GETSET(fmi3Int32, Int32)
GETSET(fmi3UInt32, UInt32)
GETSET(fmi3Int64, Int64)
GETSET(fmi3UInt64, UInt64)
GETSET(fmi3Boolean, Boolean)
GETSET(fmi3String, String)
FORWARD3(fmi3GetBinary, ALLOWED, (I i, VR vr, size_t nvr, size_t sizes[], fmi3Binary v[], size_t nv),
        (REAL, vr, nvr, sizes, v, nv))
FORWARD3(fmi3SetBinary, REFUSED, (I i, VR vr, size_t nvr, const size_t sizes[], const fmi3Binary v[], size_t nv),
        (REAL, vr, nvr, sizes, v, nv))
FORWARD3(fmi3GetClock, REFUSED, (I i, VR vr, size_t nvr, fmi3Clock v[]), (REAL, vr, nvr, v))
FORWARD3(fmi3SetClock, REFUSED, (I i, VR vr, size_t nvr, const fmi3Clock v[]), (REAL, vr, nvr, v))

FORWARD3(fmi3GetNumberOfVariableDependencies, REFUSED, (I i, fmi3ValueReference vr, size_t *n), (REAL, vr, n))
FORWARD3(fmi3GetVariableDependencies, REFUSED,
        (I i, fmi3ValueReference dep, size_t ed[], fmi3ValueReference ind[], size_t ei[],
         fmi3DependencyKind kinds[], size_t n),
        (REAL, dep, ed, ind, ei, kinds, n))

FORWARD3(fmi3GetFMUState, ALLOWED, (I i, fmi3FMUState *s), (REAL, s))
FORWARD3(fmi3SetFMUState, ALLOWED, (I i, fmi3FMUState s), (REAL, s))
FORWARD3(fmi3FreeFMUState, ALLOWED, (I i, fmi3FMUState *s), (REAL, s))
FORWARD3(fmi3SerializedFMUStateSize, ALLOWED, (I i, fmi3FMUState s, size_t *n), (REAL, s, n))
FORWARD3(fmi3SerializeFMUState, ALLOWED, (I i, fmi3FMUState s, fmi3Byte b[], size_t n), (REAL, s, b, n))
FORWARD3(fmi3DeserializeFMUState, ALLOWED, (I i, const fmi3Byte b[], size_t n, fmi3FMUState *s),
        (REAL, b, n, s))

#define DERIVATIVE(name)                                                                                 \
    FORWARD3(name, ALLOWED, (I i, VR u, size_t nu, VR k, size_t nk, const fmi3Float64 seed[], size_t ns,  \
                               fmi3Float64 sens[], size_t nsens),                                        \
            (REAL, u, nu, k, nk, seed, ns, sens, nsens))
DERIVATIVE(fmi3GetDirectionalDerivative)
DERIVATIVE(fmi3GetAdjointDerivative)

FORWARD3(fmi3GetIntervalDecimal, REFUSED, (I i, VR vr, size_t n, fmi3Float64 v[], fmi3IntervalQualifier q[]),
        (REAL, vr, n, v, q))
FORWARD3(fmi3GetIntervalFraction, REFUSED,
        (I i, VR vr, size_t n, fmi3UInt64 c[], fmi3UInt64 r[], fmi3IntervalQualifier q[]), (REAL, vr, n, c, r, q))
FORWARD3(fmi3GetShiftDecimal, REFUSED, (I i, VR vr, size_t n, fmi3Float64 v[]), (REAL, vr, n, v))
FORWARD3(fmi3GetShiftFraction, REFUSED, (I i, VR vr, size_t n, fmi3UInt64 c[], fmi3UInt64 r[]),
        (REAL, vr, n, c, r))
FORWARD3(fmi3SetIntervalDecimal, REFUSED, (I i, VR vr, size_t n, const fmi3Float64 v[]), (REAL, vr, n, v))
FORWARD3(fmi3SetIntervalFraction, REFUSED, (I i, VR vr, size_t n, const fmi3UInt64 c[], const fmi3UInt64 r[]),
        (REAL, vr, n, c, r))
FORWARD3(fmi3SetShiftDecimal, REFUSED, (I i, VR vr, size_t n, const fmi3Float64 v[]), (REAL, vr, n, v))
FORWARD3(fmi3SetShiftFraction, REFUSED, (I i, VR vr, size_t n, const fmi3UInt64 c[], const fmi3UInt64 r[]),
        (REAL, vr, n, c, r))
FORWARD3(fmi3UpdateDiscreteStates, REFUSED,
        (I i, fmi3Boolean *update, fmi3Boolean *terminate, fmi3Boolean *nominals, fmi3Boolean *values,
         fmi3Boolean *nextDefined, fmi3Float64 *next),
        (REAL, update, terminate, nominals, values, nextDefined, next))

/* model exchange */
FORWARD3(fmi3CompletedIntegratorStep, REFUSED,
        (I i, fmi3Boolean noSetPrior, fmi3Boolean *enterEventMode, fmi3Boolean *terminate),
        (REAL, noSetPrior, enterEventMode, terminate))
FORWARD3(fmi3SetTime, REFUSED, (I i, fmi3Float64 t), (REAL, t))
FORWARD3(fmi3SetContinuousStates, REFUSED, (I i, const fmi3Float64 x[], size_t n), (REAL, x, n))
FORWARD3(fmi3GetContinuousStateDerivatives, ALLOWED, (I i, fmi3Float64 dx[], size_t n), (REAL, dx, n))
FORWARD3(fmi3GetEventIndicators, ALLOWED, (I i, fmi3Float64 z[], size_t n), (REAL, z, n))
FORWARD3(fmi3GetContinuousStates, ALLOWED, (I i, fmi3Float64 x[], size_t n), (REAL, x, n))
FORWARD3(fmi3GetNominalsOfContinuousStates, ALLOWED, (I i, fmi3Float64 x[], size_t n), (REAL, x, n))
FORWARD3(fmi3GetNumberOfEventIndicators, REFUSED, (I i, size_t *n), (REAL, n))
FORWARD3(fmi3GetNumberOfContinuousStates, REFUSED, (I i, size_t *n), (REAL, n))

/* co-simulation and scheduled execution */
FORWARD3(fmi3GetOutputDerivatives, ALLOWED,
        (I i, VR vr, size_t nvr, const fmi3Int32 orders[], fmi3Float64 v[], size_t nv), (REAL, vr, nvr, orders, v, nv))
FORWARD3(fmi3DoStep, REFUSED,
        (I i, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSetPrior, fmi3Boolean *eventHandlingNeeded,
         fmi3Boolean *terminate, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime),
        (REAL, t, h, noSetPrior, eventHandlingNeeded, terminate, earlyReturn, lastSuccessfulTime))
FORWARD3(fmi3ActivateModelPartition, REFUSED, (I i, fmi3ValueReference clock, fmi3Float64 t), (REAL, clock, t))
