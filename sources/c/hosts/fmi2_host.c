/* fmi2_host: a minimal non-Python FMI 2.0 co-simulation host, to check that the
 * project's FMUs (Python ones included) load in a program that is not CPython.
 *
 *   fmi2_host UNZIPPED_FMU_DIR MODEL_IDENTIFIER GUID STEPS STEP_SIZE OUT_VR [VR=VALUE ...]
 *
 * Loads binaries/linux64/MODEL_IDENTIFIER.so, instantiates it with the FMU's resources
 * directory, sets the given Real values before initialisation, steps STEPS times with a
 * fixed STEP_SIZE (t = k*STEP_SIZE) and prints the Real OUT_VR after the last step as
 * "%.17g". Exit code 0 only if every call returned fmi2OK or fmi2Warning.
 *
 * Build: gcc -std=c99 -I<fmpy>/c-code fmi2_host.c -o fmi2_host -ldl
 * A Python FMU (pythonfmu) needs the matching libpython loaded globally first:
 *   LD_PRELOAD=/path/to/libpython3.11.so.1.0 PYTHONHOME=/path/to/prefix ./fmi2_host ...
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    va_list ap;
    (void)env;
    fprintf(stderr, "[%s %d %s] ", name ? name : "", (int)status, category ? category : "");
    va_start(ap, message);
    vfprintf(stderr, message, ap);
    va_end(ap);
    fputc('\n', stderr);
}

#define LOAD(var, type, name)                                                 \
    type *var = (type *)dlsym(lib, name);                                     \
    if (!var) {                                                               \
        fprintf(stderr, "missing symbol %s\n", name);                         \
        return 3;                                                             \
    }
#define CHECK(call)                                                           \
    if ((call) > fmi2Warning) {                                               \
        fprintf(stderr, "%s failed\n", #call);                                \
        return 4;                                                             \
    }

int main(int argc, char **argv) {
    char path[4096], uri[4200];
    void *lib;
    int i, k, steps;
    double h, out;
    fmi2ValueReference out_vr;
    fmi2Component c;
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    if (argc < 7) {
        fprintf(stderr, "usage: %s DIR MODEL_IDENTIFIER GUID STEPS STEP_SIZE OUT_VR [VR=VALUE ...]\n", argv[0]);
        return 2;
    }
    steps = atoi(argv[4]);
    h = atof(argv[5]);
    out_vr = (fmi2ValueReference)strtoul(argv[6], NULL, 10);
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", argv[1], argv[2]);
    snprintf(uri, sizeof uri, "file://%s/resources", argv[1]);
    lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen: %s\n", dlerror());
        return 3;
    }
    {
        LOAD(instantiate, fmi2InstantiateTYPE, "fmi2Instantiate")
        LOAD(setup, fmi2SetupExperimentTYPE, "fmi2SetupExperiment")
        LOAD(enter, fmi2EnterInitializationModeTYPE, "fmi2EnterInitializationMode")
        LOAD(exit_, fmi2ExitInitializationModeTYPE, "fmi2ExitInitializationMode")
        LOAD(set_real, fmi2SetRealTYPE, "fmi2SetReal")
        LOAD(get_real, fmi2GetRealTYPE, "fmi2GetReal")
        LOAD(do_step, fmi2DoStepTYPE, "fmi2DoStep")
        LOAD(terminate, fmi2TerminateTYPE, "fmi2Terminate")
        LOAD(free_instance, fmi2FreeInstanceTYPE, "fmi2FreeInstance")
        c = instantiate("host", fmi2CoSimulation, argv[3], uri, &cb, fmi2False, fmi2True);
        if (!c) {
            fprintf(stderr, "fmi2Instantiate returned NULL\n");
            return 4;
        }
        CHECK(setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0))
        for (i = 7; i < argc; i++) {
            fmi2ValueReference vr = (fmi2ValueReference)strtoul(argv[i], NULL, 10);
            const char *eq = strchr(argv[i], '=');
            fmi2Real value = eq ? atof(eq + 1) : 0.0;
            CHECK(set_real(c, &vr, 1, &value))
        }
        CHECK(enter(c))
        CHECK(exit_(c))
        for (k = 0; k < steps; k++) CHECK(do_step(c, k * h, h, fmi2True))
        CHECK(get_real(c, &out_vr, 1, &out))
        printf("%.17g\n", out);
        CHECK(terminate(c))
        free_instance(c);
    }
    return 0;
}
