/*
 * fmi3_host: a minimal FMI 3.0 co-simulation importer in plain C (the FMI 3 counterpart of
 * fmi2_host.c, with the same arguments and output).
 *
 * It dlopen()s an FMU's binary with RTLD_LOCAL, as non-Python hosts do, and drives it through
 *
 *   fmi3InstantiateCoSimulation -> set start values -> enter/exit initialization
 *   -> loop { set inputs, fmi3DoStep } -> terminate -> free
 *
 * printing the requested Float64 outputs at every communication point (CSV, time first).
 *
 * Usage:
 *   fmi3_host BINARY RESOURCE_PATH TOKEN INSTANCE STEP N [--set VR=VALUE]... [--get VR]... [--logging]
 *
 *   BINARY         path of binaries/x86_64-linux/<modelIdentifier>.so of an extracted FMU
 *   RESOURCE_PATH  the extracted FMU's resources directory, ending in '/' (FMI 3.0: a path)
 *   TOKEN          the instantiationToken of the model description
 *   --int VR=V     an Int32 start value set before initialization
 *   --inputs FILE  Float64 inputs per communication point, as in fmi2_host (first line the value
 *                  references, line k+2 the values set at point k, before the outputs are read)
 *   --trace        as in fmi2_host: every call's status on stdout, the whole sequence run
 *
 * The FMI 3.0 types and signatures are declared here from the standard (section 2.2).
 * Exit status: 0 on success, 1 when the FMU could not be loaded or returned an error,
 * 2 on bad arguments.
 */
#include <dlfcn.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi3Instance;
typedef void *fmi3InstanceEnvironment;
typedef uint32_t fmi3ValueReference;
typedef double fmi3Float64;
typedef bool fmi3Boolean;
typedef const char *fmi3String;
typedef enum { fmi3OK, fmi3Warning, fmi3Discard, fmi3Error, fmi3Fatal } fmi3Status;
typedef void (*fmi3LogMessageCallback)(fmi3InstanceEnvironment, fmi3Status, fmi3String, fmi3String);

typedef fmi3Instance (*Instantiate_t)(fmi3String, fmi3String, fmi3String, fmi3Boolean, fmi3Boolean, fmi3Boolean,
                                      fmi3Boolean, const fmi3ValueReference *, size_t, fmi3InstanceEnvironment,
                                      fmi3LogMessageCallback, void *);
typedef fmi3Status (*EnterInit_t)(fmi3Instance, fmi3Boolean, fmi3Float64, fmi3Float64, fmi3Boolean, fmi3Float64);
typedef fmi3Status (*Instance_t)(fmi3Instance);
typedef void (*FreeInstance_t)(fmi3Instance);
typedef fmi3Status (*SetFloat64_t)(fmi3Instance, const fmi3ValueReference *, size_t, const fmi3Float64 *, size_t);
typedef fmi3Status (*SetInt32_t)(fmi3Instance, const fmi3ValueReference *, size_t, const int32_t *, size_t);
typedef fmi3Status (*GetFloat64_t)(fmi3Instance, const fmi3ValueReference *, size_t, fmi3Float64 *, size_t);
typedef fmi3Status (*DoStep_t)(fmi3Instance, fmi3Float64, fmi3Float64, fmi3Boolean, fmi3Boolean *, fmi3Boolean *,
                               fmi3Boolean *, fmi3Float64 *);
typedef const char *(*GetVersion_t)(void);

#define MAX_VARS 64

#define HOST_NAME "fmi3_host"
#define HOST_VR fmi3ValueReference
#include "host_inputs.h"

static void host_logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    fprintf(stderr, "[%s|%d|%s] %s\n", env ? (const char *)env : "?", (int)status, category ? category : "",
            message ? message : "");
}

static void *need(void *lib, const char *name)
{
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "fmi3_host: the FMU binary does not export %s\n", name);
        exit(1);
    }
    return f;
}

static int trace = 0;  /* --trace: print every call's status and go on after a failure */
static int failures = 0;

static void check(fmi3Status s, const char *what)
{
    if (trace) printf("%s %d\n", what, (int)s);
    if (s > fmi3Warning) {
        fprintf(stderr, "fmi3_host: %s returned status %d\n", what, (int)s);
        failures++;
        if (!trace) exit(1);
    }
}

int main(int argc, char **argv)
{
    fmi3ValueReference set_vr[MAX_VARS], get_vr[MAX_VARS];
    fmi3Float64 set_val[MAX_VARS], out[MAX_VARS], last;
    fmi3Boolean event, stop, early;
    fmi3ValueReference int_vr[MAX_VARS];
    int32_t int_val[MAX_VARS];
    size_t nset = 0, nget = 0, nint = 0, i;
    void *lib;
    fmi3Instance c;
    double h;
    long n, k;
    int a, logging = 0;

    if (argc < 7) {
        fprintf(stderr, "usage: fmi3_host BINARY RESOURCE_PATH TOKEN INSTANCE STEP N "
                        "[--set VR=VALUE]... [--get VR]... [--int VR=VALUE]... [--inputs FILE] [--logging] [--trace]\n");
        return 2;
    }
    h = strtod(argv[5], NULL);
    n = strtol(argv[6], NULL, 10);
    for (a = 7; a < argc; a++) {
        if (!strcmp(argv[a], "--set") && a + 1 < argc && nset < MAX_VARS) {
            char *eq = strchr(argv[++a], '=');
            if (!eq) { fprintf(stderr, "fmi3_host: --set needs VR=VALUE\n"); return 2; }
            set_vr[nset] = (fmi3ValueReference)strtoul(argv[a], NULL, 10);
            set_val[nset++] = strtod(eq + 1, NULL);
        } else if (!strcmp(argv[a], "--int") && a + 1 < argc && nint < MAX_VARS) {
            char *eq = strchr(argv[++a], '=');
            if (!eq) { fprintf(stderr, "fmi3_host: --int needs VR=VALUE\n"); return 2; }
            int_vr[nint] = (fmi3ValueReference)strtoul(argv[a], NULL, 10);
            int_val[nint++] = (int32_t)strtol(eq + 1, NULL, 10);
        } else if (!strcmp(argv[a], "--get") && a + 1 < argc && nget < MAX_VARS) {
            get_vr[nget++] = (fmi3ValueReference)strtoul(argv[++a], NULL, 10);
        } else if (!strcmp(argv[a], "--inputs") && a + 1 < argc) {
            if (read_inputs(argv[++a])) return 2;
        } else if (!strcmp(argv[a], "--logging")) {
            logging = 1;
        } else if (!strcmp(argv[a], "--trace")) {
            trace = 1;
        } else {
            fprintf(stderr, "fmi3_host: unexpected argument %s\n", argv[a]);
            return 2;
        }
    }

    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "fmi3_host: dlopen failed: %s\n", dlerror());
        return 1;
    }
    if (strcmp(((GetVersion_t)need(lib, "fmi3GetVersion"))(), "3.0")) {
        fprintf(stderr, "fmi3_host: the FMU is not FMI 3.0\n");
        return 1;
    }
    Instantiate_t instantiate = (Instantiate_t)need(lib, "fmi3InstantiateCoSimulation");
    EnterInit_t enter_init = (EnterInit_t)need(lib, "fmi3EnterInitializationMode");
    Instance_t exit_init = (Instance_t)need(lib, "fmi3ExitInitializationMode");
    Instance_t terminate = (Instance_t)need(lib, "fmi3Terminate");
    FreeInstance_t free_instance = (FreeInstance_t)need(lib, "fmi3FreeInstance");
    SetFloat64_t set_real = (SetFloat64_t)need(lib, "fmi3SetFloat64");
    GetFloat64_t get_real = (GetFloat64_t)need(lib, "fmi3GetFloat64");
    DoStep_t do_step = (DoStep_t)need(lib, "fmi3DoStep");

    c = instantiate(argv[4], argv[3], argv[2], false, logging != 0, false, false, NULL, 0, argv[4], host_logger,
                    NULL);
    if (!c) {
        fprintf(stderr, "fmi3_host: fmi3InstantiateCoSimulation returned NULL\n");
        return 1;
    }
    if (nset) check(set_real(c, set_vr, nset, set_val, nset), "fmi3SetFloat64");
    if (nin && nrows <= n) {
        fprintf(stderr, "fmi3_host: --inputs has %ld rows, %ld needed\n", nrows, n + 1);
        return 2;
    }
    if (nin) check(set_real(c, in_vr, nin, in_rows, nin), "fmi3SetFloat64");
    if (nint) check(((SetInt32_t)need(lib, "fmi3SetInt32"))(c, int_vr, nint, int_val, nint), "fmi3SetInt32");
    check(enter_init(c, false, 0.0, 0.0, true, h * (double)n), "fmi3EnterInitializationMode");
    check(exit_init(c), "fmi3ExitInitializationMode");
    for (k = 0; k <= n; k++) {
        double t = (double)k * h; /* time from the step counter */
        if (nin) check(set_real(c, in_vr, nin, in_rows + (size_t)k * nin, nin), "fmi3SetFloat64");
        if (nget) check(get_real(c, get_vr, nget, out, nget), "fmi3GetFloat64");
        printf("%.17g", t);
        for (i = 0; i < nget; i++) printf(",%.17g", out[i]);
        putchar('\n');
        if (k == n) break;
        if (nset) check(set_real(c, set_vr, nset, set_val, nset), "fmi3SetFloat64");
        check(do_step(c, t, h, true, &event, &stop, &early, &last), "fmi3DoStep");
    }
    check(terminate(c), "fmi3Terminate");
    free_instance(c);
    if (trace) printf("fmi3FreeInstance -\n");
    fflush(stdout);
    /* no dlclose: an embedded interpreter cannot be unloaded safely */
    return failures ? 1 : 0;
}
