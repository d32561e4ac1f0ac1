/* agv_system_host: runs a whole co-simulated system of FMI 2.0 co-simulation FMUs, with no
 * Python anywhere: this project's master loop (orchestrator/cosim/master.py) in plain C, for the
 * native FMUs (or any FMUs whose binaries need nothing from the host).
 *
 *   agv_system_host PLAN_FILE OUT_CSV
 *
 * PLAN_FILE is written by orchestrator/plan.py (`python -m orchestrator.plan ...`), next to
 * the unzipped FMUs it names (directories relative to the plan file). Line by line:
 *
 *   agv-plan 1
 *   step H            communication step [s]; step n runs from n*H to (n+1)*H
 *   steps N           number of base steps
 *   stop T            stop time given to fmi2SetupExperiment [s]
 *   coupling gs|jacobi
 *   monitor Y LIMIT   stop with "track_lost" when |y[Y]| > LIMIT (optional)
 *   component NAME MODEL_IDENTIFIER GUID DIR EVERY     in the master's (Gauss-Seidel) order
 *     real VR VALUE / integer VR VALUE                parameters set before initialisation
 *     pose HEADING POINT OFFSET YX YY YPHI VRX VRY VRPHI
 *                     the start pose (orchestrator.cosim.system.StartPose): from the first point
 *                     (x_d, y_d, phi_d) = y[YX], y[YY], y[YPHI] of earlier components after
 *                     their initialisation, phi0 = phi_d (HEADING tangent) or 0 (zero), and
 *                     (x0, y0) = (x_d, y_d) - OFFSET (cos phi0, sin phi0), OFFSET the
 *                     distance of the point placed there (POINT axle or controlled) ahead
 *                     of the drive-unit axle; parameters VRX, VRY, VRPHI := x0, y0, phi0
 *                     (a VR of -1: set explicitly, left alone)
 *     output VR NAME  the component's outputs, in the order of the output array y
 *     input VR Y      input VR := y[Y] (Gauss-Seidel) or the previous step's y[Y] (Jacobi)
 *   end
 *
 * Each base step n, each component due (EVERY = e: it steps when n % e == 0 with step
 * e*H; it publishes its outputs at once in Gauss-Seidel coupling, in the last base step of
 * its long step in Jacobi coupling, as the master does) sets its inputs, steps and gets its
 * outputs. OUT_CSV gets "time,NAME..." and one row per step, t = (n+1)*H, every number as
 * "%.17g" (reads back as the same double). The run stops early, like the master's, when an
 * output is non-finite or beyond 1e12 ("diverged") or |y[Y]| of the monitor exceeds its
 * limit ("track_lost").
 * The last line on stderr is "REASON STEPS". Exit code 0 finished, 1 stopped early, 2 bad
 * plan or usage, 3 an FMU did not load, 4 an FMI call failed.
 *
 * Build (Linux):  gcc -std=c99 -O2 -I<fmpy>/c-code agv_system_host.c -o agv_system_host -ldl -lm
 * Build (win64):  x86_64-w64-mingw32-gcc -std=c99 -O2 -D__USE_MINGW_ANSI_STDIO=1
 *                 -I<fmpy>/c-code agv_system_host.c -o agv_system_host.exe
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _WIN32
#include <windows.h>
#define BINARY_DIR "win64"
#define BINARY_EXT ".dll"
#else
#include <dlfcn.h>
#define BINARY_DIR "linux64"
#define BINARY_EXT ".so"
#endif

#include "fmi2Functions.h"

#include "agv_coupling.h" /* the step-visibility rule, shared with the master's kernel */

#define MAX_COMPONENTS 32
#define MAX_VARS 256
#define BOUND 1e12

typedef struct {
    char name[64], model[128], guid[64], dir[1024];
    long every;
    int n_real, n_int, n_out, n_in, has_pose, pose_tangent;
    fmi2ValueReference real_vr[MAX_VARS], int_vr[MAX_VARS];
    long pose_y[3], pose_vr[3];
    double pose_offset;
    fmi2ValueReference out_vr[MAX_VARS], in_vr[MAX_VARS];
    double real_value[MAX_VARS];
    int int_value[MAX_VARS];
    long in_y[MAX_VARS], y0;
    char out_name[MAX_VARS][64];
    double in_buf[MAX_VARS];
    fmi2Component c;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2DoStepTYPE *do_step;
} Component;

static Component comps[MAX_COMPONENTS];
static int n_comps;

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

static int bad_plan(const char *path, int line, const char *what) {
    fprintf(stderr, "%s:%d: %s\n", path, line, what);
    return 2;
}

static void *load_symbol(void *lib, const char *name) {
#ifdef _WIN32
    return (void *)GetProcAddress((HMODULE)lib, name);
#else
    return dlsym(lib, name);
#endif
}

#define CALL(k, what, call)                                                  \
    if ((call) > fmi2Warning) {                                              \
        fprintf(stderr, "%s: %s failed\n", (k)->name, what);                 \
        return 4;                                                            \
    }

/* Load, instantiate and initialise component k (its start pose reads y). */
static int initialise(Component *k, const char *base, double stop, const double *y) {
    static fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    char path[2200], uri[2300];
    void *lib;
    int j;
    fmi2InstantiateTYPE *instantiate;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit_;
    fmi2SetIntegerTYPE *set_int;
    snprintf(path, sizeof path, "%s/%s/binaries/%s/%s%s", base, k->dir, BINARY_DIR, k->model, BINARY_EXT);
    snprintf(uri, sizeof uri, "file:///%s/%s/resources", base, k->dir);
#ifdef _WIN32
    for (char *p = path; *p; p++)
        if (*p == '/') *p = '\\';
    lib = (void *)LoadLibraryA(path);
#else
    lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
#endif
    if (!lib) {
        fprintf(stderr, "%s: cannot load %s\n", k->name, path);
        return 3;
    }
    instantiate = (fmi2InstantiateTYPE *)load_symbol(lib, "fmi2Instantiate");
    setup = (fmi2SetupExperimentTYPE *)load_symbol(lib, "fmi2SetupExperiment");
    enter = (fmi2EnterInitializationModeTYPE *)load_symbol(lib, "fmi2EnterInitializationMode");
    exit_ = (fmi2ExitInitializationModeTYPE *)load_symbol(lib, "fmi2ExitInitializationMode");
    set_int = (fmi2SetIntegerTYPE *)load_symbol(lib, "fmi2SetInteger");
    k->set_real = (fmi2SetRealTYPE *)load_symbol(lib, "fmi2SetReal");
    k->get_real = (fmi2GetRealTYPE *)load_symbol(lib, "fmi2GetReal");
    k->do_step = (fmi2DoStepTYPE *)load_symbol(lib, "fmi2DoStep");
    if (!instantiate || !setup || !enter || !exit_ || !set_int || !k->set_real || !k->get_real || !k->do_step) {
        fprintf(stderr, "%s: %s lacks an FMI 2.0 function\n", k->name, path);
        return 3;
    }
    k->c = instantiate(k->name, fmi2CoSimulation, k->guid, uri, &cb, fmi2False, fmi2False);
    if (!k->c) {
        fprintf(stderr, "%s: fmi2Instantiate failed\n", k->name);
        return 3;
    }
    CALL(k, "fmi2SetupExperiment", setup(k->c, fmi2False, 0.0, 0.0, fmi2True, stop))
    if (k->n_real) CALL(k, "fmi2SetReal (parameters)", k->set_real(k->c, k->real_vr, k->n_real, k->real_value))
    if (k->n_int) CALL(k, "fmi2SetInteger (parameters)", set_int(k->c, k->int_vr, k->n_int, k->int_value))
    if (k->has_pose) { /* orchestrator.cosim.system.StartPose.pose */
        double x_d = y[k->pose_y[0]], y_d = y[k->pose_y[1]], phi_d = y[k->pose_y[2]], pose[3];
        double phi0 = k->pose_tangent ? phi_d : 0.0;
        pose[0] = k->pose_offset != 0.0 ? x_d - k->pose_offset * cos(phi0) : x_d;
        pose[1] = k->pose_offset != 0.0 ? y_d - k->pose_offset * sin(phi0) : y_d;
        pose[2] = phi0;
        for (j = 0; j < 3; j++)
            if (k->pose_vr[j] >= 0) {
                fmi2ValueReference vr = (fmi2ValueReference)k->pose_vr[j];
                CALL(k, "fmi2SetReal (start pose)", k->set_real(k->c, &vr, 1, &pose[j]))
            }
    }
    CALL(k, "fmi2EnterInitializationMode", enter(k->c))
    CALL(k, "fmi2ExitInitializationMode", exit_(k->c))
    return 0;
}

static int read_plan(const char *path, double *h, long *steps, double *stop, int *jacobi, long *mon,
                     double *limit) {
    FILE *f = fopen(path, "r");
    char line[4096], word[32];
    int n = 0, version = 0;
    Component *k = NULL;
    long ny = 0;
    if (!f) {
        fprintf(stderr, "cannot open %s\n", path);
        return 2;
    }
    *mon = -1;
    while (fgets(line, sizeof line, f)) {
        n++;
        if (sscanf(line, "%31s", word) != 1 || word[0] == '#') continue;
        if (!strcmp(word, "agv-plan")) {
            if (sscanf(line, "%*s %d", &version) != 1 || version != 1) return bad_plan(path, n, "not an agv-plan 1 file");
        } else if (!version) {
            return bad_plan(path, n, "the first line must be 'agv-plan 1'");
        } else if (!strcmp(word, "step")) {
            if (sscanf(line, "%*s %lf", h) != 1 || !(*h > 0)) return bad_plan(path, n, "step H > 0");
        } else if (!strcmp(word, "steps")) {
            if (sscanf(line, "%*s %ld", steps) != 1 || *steps < 0) return bad_plan(path, n, "steps N >= 0");
        } else if (!strcmp(word, "stop")) {
            if (sscanf(line, "%*s %lf", stop) != 1) return bad_plan(path, n, "stop T");
        } else if (!strcmp(word, "coupling")) {
            char c[16];
            if (sscanf(line, "%*s %15s", c) != 1 || (strcmp(c, "gs") && strcmp(c, "jacobi")))
                return bad_plan(path, n, "coupling gs|jacobi");
            *jacobi = !strcmp(c, "jacobi");
        } else if (!strcmp(word, "monitor")) {
            if (sscanf(line, "%*s %ld %lf", mon, limit) != 2) return bad_plan(path, n, "monitor Y LIMIT");
        } else if (!strcmp(word, "component")) {
            if (n_comps == MAX_COMPONENTS) return bad_plan(path, n, "too many components");
            k = &comps[n_comps++];
            if (sscanf(line, "%*s %63s %127s %63s %1023s %ld", k->name, k->model, k->guid, k->dir, &k->every) != 5 ||
                k->every < 1)
                return bad_plan(path, n, "component NAME MODEL_IDENTIFIER GUID DIR EVERY");
            k->y0 = ny;
        } else if (!k) {
            return bad_plan(path, n, "a variable line before any component");
        } else if (!strcmp(word, "real")) {
            if (k->n_real == MAX_VARS || sscanf(line, "%*s %u %lf", &k->real_vr[k->n_real], &k->real_value[k->n_real]) != 2)
                return bad_plan(path, n, "real VR VALUE");
            k->n_real++;
        } else if (!strcmp(word, "integer")) {
            if (k->n_int == MAX_VARS || sscanf(line, "%*s %u %d", &k->int_vr[k->n_int], &k->int_value[k->n_int]) != 2)
                return bad_plan(path, n, "integer VR VALUE");
            k->n_int++;
        } else if (!strcmp(word, "pose")) {
            char heading[16], point[16];
            int j;
            if (k->has_pose ||
                sscanf(line, "%*s %15s %15s %lf %ld %ld %ld %ld %ld %ld", heading, point, &k->pose_offset,
                       &k->pose_y[0], &k->pose_y[1], &k->pose_y[2], &k->pose_vr[0], &k->pose_vr[1],
                       &k->pose_vr[2]) != 9 ||
                (strcmp(heading, "zero") && strcmp(heading, "tangent")) ||
                (strcmp(point, "axle") && strcmp(point, "controlled")))
                return bad_plan(path, n, "pose zero|tangent axle|controlled OFFSET YX YY YPHI VRX VRY VRPHI");
            for (j = 0; j < 3; j++)
                if (k->pose_y[j] < 0 || k->pose_y[j] >= k->y0)
                    return bad_plan(path, n, "pose: Y must be an output of an earlier component");
            k->has_pose = 1;
            k->pose_tangent = !strcmp(heading, "tangent");
        } else if (!strcmp(word, "output")) {
            if (k->n_out == MAX_VARS || sscanf(line, "%*s %u %63s", &k->out_vr[k->n_out], k->out_name[k->n_out]) != 2)
                return bad_plan(path, n, "output VR NAME");
            k->n_out++;
            ny++;
        } else if (!strcmp(word, "input")) {
            if (k->n_in == MAX_VARS || sscanf(line, "%*s %u %ld", &k->in_vr[k->n_in], &k->in_y[k->n_in]) != 2)
                return bad_plan(path, n, "input VR Y");
            k->n_in++;
        } else if (!strcmp(word, "end")) {
            break;
        } else {
            return bad_plan(path, n, "unknown line");
        }
    }
    fclose(f);
    {
        int i, j;
        for (i = 0; i < n_comps; i++)
            for (j = 0; j < comps[i].n_in; j++)
                if (comps[i].in_y[j] < 0 || comps[i].in_y[j] >= ny) return bad_plan(path, n, "input Y out of range");
        if (*mon >= ny) return bad_plan(path, n, "monitor Y out of range");
    }
    return n_comps ? 0 : bad_plan(path, n, "no component");
}

int main(int argc, char **argv) {
    double h = 0, stop = 0, limit = INFINITY, *y, *y_prev;
    long steps = 0, mon = -1, n, ny = 0;
    int jacobi = 0, rc, i, j;
    char base[1024];
    const char *reason = "finished";
    FILE *out;
    if (argc != 3) {
        fprintf(stderr, "usage: %s PLAN_FILE OUT_CSV\n", argv[0]);
        return 2;
    }
    rc = read_plan(argv[1], &h, &steps, &stop, &jacobi, &mon, &limit);
    if (rc) return rc;
    snprintf(base, sizeof base, "%s", argv[1]); /* the plan's directory */
    {
        char *slash = strrchr(base, '/'), *bslash = strrchr(base, '\\');
        if (bslash && (!slash || bslash > slash)) slash = bslash;
        if (slash) *slash = '\0'; else strcpy(base, ".");
    }
    for (i = 0; i < n_comps; i++) ny += comps[i].n_out;
    y = (double *)calloc((size_t)ny + 1, sizeof(double));
    y_prev = (double *)calloc((size_t)ny + 1, sizeof(double));
    if (!y || !y_prev) return 2;
    for (i = 0; i < n_comps; i++) { /* in order: a start pose reads earlier outputs */
        Component *k = &comps[i];
        rc = initialise(k, base, stop, y);
        if (rc) return rc;
        if (k->n_out) CALL(k, "fmi2GetReal (initial outputs)", k->get_real(k->c, k->out_vr, k->n_out, y + k->y0))
    }
    out = fopen(argv[2], "w");
    if (!out) {
        fprintf(stderr, "cannot write %s\n", argv[2]);
        return 2;
    }
    fputs("time", out);
    for (i = 0; i < n_comps; i++)
        for (j = 0; j < comps[i].n_out; j++) fprintf(out, ",%s.%s", comps[i].name, comps[i].out_name[j]);
    fputc('\n', out);
    for (n = 0; n < steps; n++) {
        double t = (double)n * h, sum2 = 0.0;
        const double *src = agv_input_source(jacobi, y, y_prev);
        if (jacobi) memcpy(y_prev, y, sizeof(double) * (size_t)ny);
        for (i = 0; i < n_comps; i++) {
            Component *k = &comps[i];
            int steps_now = agv_steps_at(n, k->every);
            int gets_now = agv_gets_at(n, k->every, jacobi);
            if (steps_now) {
                for (j = 0; j < k->n_in; j++) k->in_buf[j] = src[k->in_y[j]];
                if (k->n_in) CALL(k, "fmi2SetReal", k->set_real(k->c, k->in_vr, k->n_in, k->in_buf))
                CALL(k, "fmi2DoStep", k->do_step(k->c, t, (double)k->every * h, fmi2True))
            }
            if (gets_now && k->n_out) CALL(k, "fmi2GetReal", k->get_real(k->c, k->out_vr, k->n_out, y + k->y0))
        }
        fprintf(out, "%.17g", (double)(n + 1) * h);
        for (j = 0; j < ny; j++) {
            fprintf(out, ",%.17g", y[j]);
            sum2 += y[j] * y[j];
        }
        fputc('\n', out);
        if (!(sum2 < BOUND * BOUND)) {
            for (j = 0; j < ny; j++)
                if (!(fabs(y[j]) < BOUND)) reason = "diverged";
        }
        if (strcmp(reason, "finished")) {
            n++;
            break;
        }
        if (mon >= 0 && !(fabs(y[mon]) <= limit)) {
            reason = "track_lost";
            n++;
            break;
        }
    }
    fclose(out);
    fprintf(stderr, "%s %ld\n", reason, n);
    return strcmp(reason, "finished") ? 1 : 0;
}
