/*
 * fmi3_python_shim.c: makes a pythonfmu3 FMU (FMI 3.0) loadable by a host that is not a
 * Python process; the FMI 3.0 counterpart of fmi2_python_shim.c, with the same loader
 * (python_shim_loader.h): on the first fmi3Instantiate* it starts (or finds) the build-time
 * interpreter, loads pythonfmu3's binary <modelIdentifier>_pythonfmu.so beside it and
 * forwards every fmi3 function to it.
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

EXPORT fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible, fmi3Boolean loggingOn,
    fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed, VR required, size_t nRequired,
    fmi3InstanceEnvironment env, fmi3LogMessageCallback log, fmi3IntermediateUpdateCallback update)
{
    typedef fmi3Instance (*F)(fmi3String, fmi3String, fmi3String, fmi3Boolean, fmi3Boolean, fmi3Boolean,
                              fmi3Boolean, VR, size_t, fmi3InstanceEnvironment, fmi3LogMessageCallback,
                              fmi3IntermediateUpdateCallback);
    F f = (F)real_or_log("fmi3InstantiateCoSimulation", name, env, log);
    return f ? f(name, token, resources, visible, loggingOn, eventModeUsed, earlyReturnAllowed, required,
                 nRequired, env, log, update) : NULL;
}

EXPORT fmi3Instance fmi3InstantiateModelExchange(
    fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible, fmi3Boolean loggingOn,
    fmi3InstanceEnvironment env, fmi3LogMessageCallback log)
{
    typedef fmi3Instance (*F)(fmi3String, fmi3String, fmi3String, fmi3Boolean, fmi3Boolean,
                              fmi3InstanceEnvironment, fmi3LogMessageCallback);
    F f = (F)real_or_log("fmi3InstantiateModelExchange", name, env, log);
    return f ? f(name, token, resources, visible, loggingOn, env, log) : NULL;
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
    return f ? f(name, token, resources, visible, loggingOn, env, log, clockUpdate, lock, unlock) : NULL;
}

/* ---- every other function, forwarded ---------------------------------------------------- */
#define MODE(name) FORWARD(fmi3Status, name, (I i), (i), fmi3Error)
#define GETSET(T, Name)                                                                                  \
    FORWARD(fmi3Status, fmi3Get##Name, (I i, VR vr, size_t nvr, T v[], size_t nv), (i, vr, nvr, v, nv),  \
            fmi3Error)                                                                                   \
    FORWARD(fmi3Status, fmi3Set##Name, (I i, VR vr, size_t nvr, const T v[], size_t nv),                 \
            (i, vr, nvr, v, nv), fmi3Error)

FORWARD_VOID(fmi3FreeInstance, (I i), (i))
FORWARD(fmi3Status, fmi3SetDebugLogging, (I i, fmi3Boolean on, size_t n, const fmi3String cat[]),
        (i, on, n, cat), fmi3Error)
FORWARD(fmi3Status, fmi3EnterInitializationMode,
        (I i, fmi3Boolean tolDef, fmi3Float64 tol, fmi3Float64 t0, fmi3Boolean stopDef, fmi3Float64 t1),
        (i, tolDef, tol, t0, stopDef, t1), fmi3Error)
MODE(fmi3ExitInitializationMode)
MODE(fmi3EnterEventMode)
MODE(fmi3Terminate)
MODE(fmi3Reset)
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
FORWARD(fmi3Status, fmi3GetBinary, (I i, VR vr, size_t nvr, size_t sizes[], fmi3Binary v[], size_t nv),
        (i, vr, nvr, sizes, v, nv), fmi3Error)
FORWARD(fmi3Status, fmi3SetBinary, (I i, VR vr, size_t nvr, const size_t sizes[], const fmi3Binary v[], size_t nv),
        (i, vr, nvr, sizes, v, nv), fmi3Error)
FORWARD(fmi3Status, fmi3GetClock, (I i, VR vr, size_t nvr, fmi3Clock v[]), (i, vr, nvr, v), fmi3Error)
FORWARD(fmi3Status, fmi3SetClock, (I i, VR vr, size_t nvr, const fmi3Clock v[]), (i, vr, nvr, v), fmi3Error)

FORWARD(fmi3Status, fmi3GetNumberOfVariableDependencies, (I i, fmi3ValueReference vr, size_t *n), (i, vr, n),
        fmi3Error)
FORWARD(fmi3Status, fmi3GetVariableDependencies,
        (I i, fmi3ValueReference dep, size_t ed[], fmi3ValueReference ind[], size_t ei[],
         fmi3DependencyKind kinds[], size_t n),
        (i, dep, ed, ind, ei, kinds, n), fmi3Error)

FORWARD(fmi3Status, fmi3GetFMUState, (I i, fmi3FMUState *s), (i, s), fmi3Error)
FORWARD(fmi3Status, fmi3SetFMUState, (I i, fmi3FMUState s), (i, s), fmi3Error)
FORWARD(fmi3Status, fmi3FreeFMUState, (I i, fmi3FMUState *s), (i, s), fmi3Error)
FORWARD(fmi3Status, fmi3SerializedFMUStateSize, (I i, fmi3FMUState s, size_t *n), (i, s, n), fmi3Error)
FORWARD(fmi3Status, fmi3SerializeFMUState, (I i, fmi3FMUState s, fmi3Byte b[], size_t n), (i, s, b, n),
        fmi3Error)
FORWARD(fmi3Status, fmi3DeserializeFMUState, (I i, const fmi3Byte b[], size_t n, fmi3FMUState *s),
        (i, b, n, s), fmi3Error)

#define DERIVATIVE(name)                                                                                 \
    FORWARD(fmi3Status, name, (I i, VR u, size_t nu, VR k, size_t nk, const fmi3Float64 seed[], size_t ns,  \
                               fmi3Float64 sens[], size_t nsens),                                        \
            (i, u, nu, k, nk, seed, ns, sens, nsens), fmi3Error)
DERIVATIVE(fmi3GetDirectionalDerivative)
DERIVATIVE(fmi3GetAdjointDerivative)

FORWARD(fmi3Status, fmi3GetIntervalDecimal, (I i, VR vr, size_t n, fmi3Float64 v[], fmi3IntervalQualifier q[]),
        (i, vr, n, v, q), fmi3Error)
FORWARD(fmi3Status, fmi3GetIntervalFraction,
        (I i, VR vr, size_t n, fmi3UInt64 c[], fmi3UInt64 r[], fmi3IntervalQualifier q[]), (i, vr, n, c, r, q),
        fmi3Error)
FORWARD(fmi3Status, fmi3GetShiftDecimal, (I i, VR vr, size_t n, fmi3Float64 v[]), (i, vr, n, v), fmi3Error)
FORWARD(fmi3Status, fmi3GetShiftFraction, (I i, VR vr, size_t n, fmi3UInt64 c[], fmi3UInt64 r[]),
        (i, vr, n, c, r), fmi3Error)
FORWARD(fmi3Status, fmi3SetIntervalDecimal, (I i, VR vr, size_t n, const fmi3Float64 v[]), (i, vr, n, v),
        fmi3Error)
FORWARD(fmi3Status, fmi3SetIntervalFraction, (I i, VR vr, size_t n, const fmi3UInt64 c[], const fmi3UInt64 r[]),
        (i, vr, n, c, r), fmi3Error)
FORWARD(fmi3Status, fmi3SetShiftDecimal, (I i, VR vr, size_t n, const fmi3Float64 v[]), (i, vr, n, v),
        fmi3Error)
FORWARD(fmi3Status, fmi3SetShiftFraction, (I i, VR vr, size_t n, const fmi3UInt64 c[], const fmi3UInt64 r[]),
        (i, vr, n, c, r), fmi3Error)
FORWARD(fmi3Status, fmi3UpdateDiscreteStates,
        (I i, fmi3Boolean *update, fmi3Boolean *terminate, fmi3Boolean *nominals, fmi3Boolean *values,
         fmi3Boolean *nextDefined, fmi3Float64 *next),
        (i, update, terminate, nominals, values, nextDefined, next), fmi3Error)

/* model exchange */
FORWARD(fmi3Status, fmi3CompletedIntegratorStep,
        (I i, fmi3Boolean noSetPrior, fmi3Boolean *enterEventMode, fmi3Boolean *terminate),
        (i, noSetPrior, enterEventMode, terminate), fmi3Error)
FORWARD(fmi3Status, fmi3SetTime, (I i, fmi3Float64 t), (i, t), fmi3Error)
FORWARD(fmi3Status, fmi3SetContinuousStates, (I i, const fmi3Float64 x[], size_t n), (i, x, n), fmi3Error)
FORWARD(fmi3Status, fmi3GetContinuousStateDerivatives, (I i, fmi3Float64 dx[], size_t n), (i, dx, n), fmi3Error)
FORWARD(fmi3Status, fmi3GetEventIndicators, (I i, fmi3Float64 z[], size_t n), (i, z, n), fmi3Error)
FORWARD(fmi3Status, fmi3GetContinuousStates, (I i, fmi3Float64 x[], size_t n), (i, x, n), fmi3Error)
FORWARD(fmi3Status, fmi3GetNominalsOfContinuousStates, (I i, fmi3Float64 x[], size_t n), (i, x, n), fmi3Error)
FORWARD(fmi3Status, fmi3GetNumberOfEventIndicators, (I i, size_t *n), (i, n), fmi3Error)
FORWARD(fmi3Status, fmi3GetNumberOfContinuousStates, (I i, size_t *n), (i, n), fmi3Error)

/* co-simulation and scheduled execution */
FORWARD(fmi3Status, fmi3GetOutputDerivatives,
        (I i, VR vr, size_t nvr, const fmi3Int32 orders[], fmi3Float64 v[], size_t nv), (i, vr, nvr, orders, v, nv),
        fmi3Error)
FORWARD(fmi3Status, fmi3DoStep,
        (I i, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSetPrior, fmi3Boolean *eventHandlingNeeded,
         fmi3Boolean *terminate, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime),
        (i, t, h, noSetPrior, eventHandlingNeeded, terminate, earlyReturn, lastSuccessfulTime), fmi3Error)
FORWARD(fmi3Status, fmi3ActivateModelPartition, (I i, fmi3ValueReference clock, fmi3Float64 t), (i, clock, t),
        fmi3Error)
