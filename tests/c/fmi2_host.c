/*
 * fmi2_host: a minimal FMI 2.0 co-simulation importer in plain C.
 *
 * It stands in for a non-Python FMI host (Simulink, OMSimulator, a C++ master): it
 * dlopen()s an FMU's binary with RTLD_LOCAL, as such hosts do, and drives it through the
 * standard call sequence
 *
 *   instantiate -> setup experiment -> set start values -> enter/exit initialization
 *   -> loop { set inputs, doStep } -> terminate -> free
 *
 * printing the requested outputs after initialization and after every step, one CSV row
 * per communication point (time first, then the outputs in the order asked for).
 *
 * Usage:
 *   fmi2_host BINARY RESOURCE_URI GUID INSTANCE STEP N [--set VR=VALUE]... [--get VR]...
 *             [--int VR=VALUE]... [--inputs FILE] [--logging] [--trace]
 *
 *   BINARY        path of binaries/linux64/<modelIdentifier>.so of an extracted FMU
 *   RESOURCE_URI  file:// URI of the extracted FMU's resources directory
 *   STEP          communication step size [s];  N  number of steps
 *   --set VR=V    a Real value set before initialization and again before every step
 *   --get VR      a Real output printed at every communication point
 *   --int VR=V    an Integer start value set before initialization
 *   --inputs FILE Real inputs that change from step to step: FILE's first line lists the value
 *                 references (comma-separated), line k+2 the values set at communication point
 *                 k (before initialization too for k = 0), before the outputs are read (so a
 *                 direct-feedthrough output is printed for the inputs of its row) and before
 *                 the step from it; the file needs a row for every point 0..N
 *   --logging     instantiate with loggingOn = fmi2True (FMU messages go to stderr)
 *   --trace       print "<function> <status>" on stdout after every call (besides the CSV
 *                 rows) and go on through the whole sequence after a failed call, as a host
 *                 that checks each status does; the exit status is then 1 if any call failed
 *
 * The FMI 2.0 types and function signatures are declared here directly from the standard
 * (section 2.1), so that the program needs nothing but a C compiler and libdl.
 * Exit status: 0 on success, 1 when the FMU could not be loaded or returned an error,
 * 2 on bad arguments.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef const char *fmi2String;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;

typedef struct {
    void (*logger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

typedef fmi2Component (*Instantiate_t)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                       const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
typedef fmi2Status (*SetupExperiment_t)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real,
                                        fmi2Boolean, fmi2Real);
typedef fmi2Status (*Component_t)(fmi2Component);
typedef void (*FreeInstance_t)(fmi2Component);
typedef fmi2Status (*SetReal_t)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Real *);
typedef fmi2Status (*SetInteger_t)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Integer *);
typedef fmi2Status (*GetReal_t)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *);
typedef fmi2Status (*DoStep_t)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef const char *(*GetString_t)(void);

#define MAX_VARS 64

#define HOST_NAME "fmi2_host"
#define HOST_VR fmi2ValueReference
#include "host_inputs.h"

static void host_logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                        fmi2String category, fmi2String message, ...)
{
    va_list ap;
    (void)env;
    fprintf(stderr, "[%s|%d|%s] ", instance ? instance : "?", (int)status, category ? category : "");
    va_start(ap, message);
    vfprintf(stderr, message ? message : "", ap);
    va_end(ap);
    fputc('\n', stderr);
}

static void *need(void *lib, const char *name)
{
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "fmi2_host: the FMU binary does not export %s\n", name);
        exit(1);
    }
    return f;
}

static int trace = 0;  /* --trace: print every call's status and go on after a failure */
static int failures = 0;

static void check(fmi2Status s, const char *what)
{
    if (trace) printf("%s %d\n", what, (int)s);
    if (s > fmi2Warning) {
        fprintf(stderr, "fmi2_host: %s returned status %d\n", what, (int)s);
        failures++;
        if (!trace) exit(1);
    }
}

int main(int argc, char **argv)
{
    fmi2ValueReference set_vr[MAX_VARS], get_vr[MAX_VARS];
    fmi2Real set_val[MAX_VARS], out[MAX_VARS];
    fmi2ValueReference int_vr[MAX_VARS];
    fmi2Integer int_val[MAX_VARS];
    size_t nset = 0, nget = 0, nint = 0, i;
    fmi2CallbackFunctions cb = {host_logger, calloc, free, NULL, NULL};
    void *lib;
    fmi2Component c;
    double h;
    long n, k;
    int a, logging = 0;

    if (argc < 7) {
        fprintf(stderr, "usage: fmi2_host BINARY RESOURCE_URI GUID INSTANCE STEP N "
                        "[--set VR=VALUE]... [--get VR]... [--int VR=VALUE]... [--inputs FILE] [--logging] [--trace]\n");
        return 2;
    }
    h = strtod(argv[5], NULL);
    n = strtol(argv[6], NULL, 10);
    for (a = 7; a < argc; a++) {
        if (!strcmp(argv[a], "--set") && a + 1 < argc && nset < MAX_VARS) {
            char *eq = strchr(argv[++a], '=');
            if (!eq) { fprintf(stderr, "fmi2_host: --set needs VR=VALUE\n"); return 2; }
            set_vr[nset] = (fmi2ValueReference)strtoul(argv[a], NULL, 10);
            set_val[nset++] = strtod(eq + 1, NULL);
        } else if (!strcmp(argv[a], "--int") && a + 1 < argc && nint < MAX_VARS) {
            char *eq = strchr(argv[++a], '=');
            if (!eq) { fprintf(stderr, "fmi2_host: --int needs VR=VALUE\n"); return 2; }
            int_vr[nint] = (fmi2ValueReference)strtoul(argv[a], NULL, 10);
            int_val[nint++] = (fmi2Integer)strtol(eq + 1, NULL, 10);
        } else if (!strcmp(argv[a], "--get") && a + 1 < argc && nget < MAX_VARS) {
            get_vr[nget++] = (fmi2ValueReference)strtoul(argv[++a], NULL, 10);
        } else if (!strcmp(argv[a], "--inputs") && a + 1 < argc) {
            if (read_inputs(argv[++a])) return 2;
        } else if (!strcmp(argv[a], "--logging")) {
            logging = 1;
        } else if (!strcmp(argv[a], "--trace")) {
            trace = 1;
        } else {
            fprintf(stderr, "fmi2_host: unexpected argument %s\n", argv[a]);
            return 2;
        }
    }

    /* what a C/C++ host does: local symbol scope, every symbol resolved now */
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "fmi2_host: dlopen failed: %s\n", dlerror());
        return 1;
    }
    {
        GetString_t version = (GetString_t)need(lib, "fmi2GetVersion");
        GetString_t platform = (GetString_t)need(lib, "fmi2GetTypesPlatform");
        if (strcmp(version(), "2.0") || strcmp(platform(), "default")) {
            fprintf(stderr, "fmi2_host: unexpected FMI version %s / platform %s\n", version(), platform());
            return 1;
        }
    }
    Instantiate_t instantiate = (Instantiate_t)need(lib, "fmi2Instantiate");
    SetupExperiment_t setup = (SetupExperiment_t)need(lib, "fmi2SetupExperiment");
    Component_t enter_init = (Component_t)need(lib, "fmi2EnterInitializationMode");
    Component_t exit_init = (Component_t)need(lib, "fmi2ExitInitializationMode");
    Component_t terminate = (Component_t)need(lib, "fmi2Terminate");
    FreeInstance_t free_instance = (FreeInstance_t)need(lib, "fmi2FreeInstance");
    SetReal_t set_real = (SetReal_t)need(lib, "fmi2SetReal");
    GetReal_t get_real = (GetReal_t)need(lib, "fmi2GetReal");
    DoStep_t do_step = (DoStep_t)need(lib, "fmi2DoStep");

    c = instantiate(argv[4], fmi2CoSimulation, argv[3], argv[2], &cb, 0, logging);
    if (!c) {
        fprintf(stderr, "fmi2_host: fmi2Instantiate returned NULL\n");
        return 1;
    }
    check(setup(c, 0, 0.0, 0.0, 1, h * (double)n), "fmi2SetupExperiment");
    if (nset) check(set_real(c, set_vr, nset, set_val), "fmi2SetReal");
    if (nin && nrows <= n) {
        fprintf(stderr, "fmi2_host: --inputs has %ld rows, %ld needed\n", nrows, n + 1);
        return 2;
    }
    if (nin) check(set_real(c, in_vr, nin, in_rows), "fmi2SetReal");
    if (nint) check(((SetInteger_t)need(lib, "fmi2SetInteger"))(c, int_vr, nint, int_val), "fmi2SetInteger");
    check(enter_init(c), "fmi2EnterInitializationMode");
    check(exit_init(c), "fmi2ExitInitializationMode");
    for (k = 0; k <= n; k++) {
        double t = (double)k * h; /* time from the step counter */
        if (nin) check(set_real(c, in_vr, nin, in_rows + (size_t)k * nin), "fmi2SetReal");
        if (nget) check(get_real(c, get_vr, nget, out), "fmi2GetReal");
        printf("%.17g", t);
        for (i = 0; i < nget; i++) printf(",%.17g", out[i]);
        putchar('\n');
        if (k == n) break;
        if (nset) check(set_real(c, set_vr, nset, set_val), "fmi2SetReal");
        check(do_step(c, t, h, 1), "fmi2DoStep");
    }
    check(terminate(c), "fmi2Terminate");
    free_instance(c);
    if (trace) printf("fmi2FreeInstance -\n");
    fflush(stdout);
    /* no dlclose: an embedded interpreter cannot be unloaded safely */
    return failures ? 1 : 0;
}
