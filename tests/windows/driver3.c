/* Platform check of a packaged FMI 3.0 FMU binary, the FMI 3.0 counterpart of driver.c: one
 * C source, built natively with gcc (dlopen) and with MinGW-w64 (LoadLibrary, run under
 * Wine), so the outputs of the two platforms can be compared line by line
 * (tests/windows/test_win64.py).
 *
 * usage: driver3 LIBRARY SPEC
 *
 * SPEC, one item a line (written by the test from the FMU's modelDescription.xml):
 *   token TOKEN     the instantiation token
 *   step H          the communication step (Co-Simulation) [s]
 *   steps N         the number of steps of each life cycle
 *   sample VR...    Float64 variables printed (as the hex of their bits) after each step
 *   me NX NZ        the FMU provides Model Exchange, with NX states and NZ event indicators
 *
 * What it does, each call checked against the status it must return:
 *   1. Co-Simulation: instantiate; fmi3DoStep before initialization (illegal: fmi3Error and
 *      one log message); enter and exit Initialization Mode; fmi3EnterEventMode (no Event
 *      Mode in Co-Simulation: fmi3Error); N steps of H, printing "cs K HEX..." after each;
 *      the FMU state serialized, deserialized into a handle and set back (the same bits);
 *      terminate, free;
 *   2. Model Exchange (if declared): instantiate; fmi3SetTime in Instantiated (fmi3Error);
 *      enter and exit Initialization Mode; fmi3UpdateDiscreteStates (no event pending);
 *      Continuous-Time Mode; N x 1024 explicit Euler steps of H/1024 through
 *      fmi3GetContinuousStateDerivatives, fmi3SetTime, fmi3SetContinuousStates and
 *      fmi3CompletedIntegratorStep, printing "me K HEX..." of the states and event
 *      indicators every 1024 steps; fmi3EnterEventMode, fmi3Terminate, free.
 * Log messages are printed as "log STATUS CATEGORY: MESSAGE". Exit status 0 when every call
 * returned what it should, else 1.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "platform_check.h"

/* The FMI 3.0 types the calls below use (fmi3PlatformTypes.h, fmi3FunctionTypes.h). */
typedef void *inst_t;
typedef void *state_t;
typedef unsigned int vr_t;
typedef int status_t; /* fmi3OK = 0, fmi3Warning, fmi3Discard, fmi3Error = 3 */
typedef unsigned char bool_t; /* C bool */
typedef void (*log_t)(void *, status_t, const char *, const char *);
enum { FMI3_OK = 0, FMI3_ERROR = 3 };

typedef inst_t (*instantiate_cs_t)(const char *, const char *, const char *, bool_t, bool_t,
                                   bool_t, bool_t, const vr_t *, size_t, void *, log_t, void *);
typedef inst_t (*instantiate_me_t)(const char *, const char *, const char *, bool_t, bool_t,
                                   void *, log_t);
typedef void (*free_t)(inst_t);
typedef status_t (*comp_t)(inst_t);
typedef status_t (*enter_init_t)(inst_t, bool_t, double, double, bool_t, double);
typedef status_t (*get_f64_t)(inst_t, const vr_t *, size_t, double *, size_t);
typedef status_t (*do_step_t)(inst_t, double, double, bool_t, bool_t *, bool_t *, bool_t *,
                              double *);
typedef status_t (*update_t)(inst_t, bool_t *, bool_t *, bool_t *, bool_t *, bool_t *,
                             double *);
typedef status_t (*completed_t)(inst_t, bool_t, bool_t *, bool_t *);
typedef status_t (*set_time_t)(inst_t, double);
typedef status_t (*set_x_t)(inst_t, const double *, size_t);
typedef status_t (*vector_t)(inst_t, double *, size_t);
typedef status_t (*get_state_t)(inst_t, state_t *);
typedef status_t (*set_state_t)(inst_t, state_t);
typedef status_t (*free_state_t)(inst_t, state_t *);
typedef status_t (*state_size_t)(inst_t, state_t, size_t *);
typedef status_t (*serialize_t)(inst_t, state_t, unsigned char *, size_t);
typedef status_t (*deserialize_t)(inst_t, const unsigned char *, size_t, state_t *);

static int failures = 0;

static void logger(void *env, status_t status, const char *category, const char *message) {
    (void)env;
    printf("log %d %s: %s\n", status, category, message);
}

#define CHECK(call, expected)                                                           \
    do {                                                                                \
        status_t s_ = (call);                                                           \
        if (s_ != (expected)) {                                                         \
            fprintf(stderr, "line %d: %s returned %d, expected %d\n", __LINE__, #call, \
                    s_, (expected));                                                    \
            failures++;                                                                 \
        }                                                                               \
    } while (0)

static void *need(library_t lib, const char *name) {
    void *p = symbol(lib, name);
    if (!p) {
        fprintf(stderr, "missing export %s\n", name);
        exit(2);
    }
    return p;
}
#define SYM(type, name) type name = (type)need(lib, #name)

/* Prints the line "TAG K HEX..." of the n values x. */
static void print_hex(const char *tag, long k, const double *x, size_t n) {
    print_bits(tag, k, x, n);
    printf("\n");
}

int main(int argc, char **argv) {
    if (argc != 3) {
        fprintf(stderr, "usage: driver3 LIBRARY SPEC\n");
        return 2;
    }
    char token[256] = "";
    double h = 0.0;
    long steps = 0;
    vr_t sample[512];
    size_t n_sample = 0, nx = 0, nz = 0;
    int me = 0;
    FILE *f = fopen(argv[2], "r");
    if (!f) {
        fprintf(stderr, "cannot open %s\n", argv[2]);
        return 2;
    }
    char line[1 << 14];
    while (fgets(line, sizeof line, f)) {
        char *rest = strchr(line, ' ');
        if (!rest) continue;
        *rest++ = '\0';
        if (!strcmp(line, "token")) sscanf(rest, "%255s", token);
        else if (!strcmp(line, "step")) h = strtod(rest, NULL);
        else if (!strcmp(line, "steps")) steps = strtol(rest, NULL, 10);
        else if (!strcmp(line, "me")) me = sscanf(rest, "%zu %zu", &nx, &nz) == 2;
        else if (!strcmp(line, "sample"))
            for (char *t = strtok(rest, " \r\n"); t && n_sample < 512; t = strtok(NULL, " \r\n"))
                sample[n_sample++] = (vr_t)strtoul(t, NULL, 10);
    }
    fclose(f);
    library_t lib = open_library(argv[1]);
    if (!lib) {
        fprintf(stderr, "cannot load %s\n", argv[1]);
        return 2;
    }
    SYM(instantiate_cs_t, fmi3InstantiateCoSimulation);
    SYM(instantiate_me_t, fmi3InstantiateModelExchange);
    SYM(free_t, fmi3FreeInstance);
    SYM(enter_init_t, fmi3EnterInitializationMode);
    SYM(comp_t, fmi3ExitInitializationMode);
    SYM(comp_t, fmi3EnterEventMode);
    SYM(comp_t, fmi3EnterContinuousTimeMode);
    SYM(comp_t, fmi3Terminate);
    SYM(get_f64_t, fmi3GetFloat64);
    SYM(do_step_t, fmi3DoStep);
    SYM(update_t, fmi3UpdateDiscreteStates);
    SYM(completed_t, fmi3CompletedIntegratorStep);
    SYM(set_time_t, fmi3SetTime);
    SYM(set_x_t, fmi3SetContinuousStates);
    SYM(vector_t, fmi3GetContinuousStates);
    SYM(vector_t, fmi3GetContinuousStateDerivatives);
    SYM(vector_t, fmi3GetEventIndicators);
    SYM(get_state_t, fmi3GetFMUState);
    SYM(set_state_t, fmi3SetFMUState);
    SYM(free_state_t, fmi3FreeFMUState);
    SYM(state_size_t, fmi3SerializedFMUStateSize);
    SYM(serialize_t, fmi3SerializeFMUState);
    SYM(deserialize_t, fmi3DeserializeFMUState);
    bool_t e, term, early, flags[5];
    double last, next;
    double *values = calloc(n_sample + 1, sizeof *values);

    /* 1. Co-Simulation. */
    inst_t c = fmi3InstantiateCoSimulation("cs", token, NULL, 0, 0, 0, 0, NULL, 0, NULL, logger,
                                           NULL);
    if (!c) {
        fprintf(stderr, "fmi3InstantiateCoSimulation returned NULL\n");
        return 1;
    }
    CHECK(fmi3DoStep(c, 0.0, h, 0, &e, &term, &early, &last), FMI3_ERROR);
    CHECK(fmi3EnterInitializationMode(c, 0, 0.0, 0.0, 0, 0.0), FMI3_OK);
    CHECK(fmi3ExitInitializationMode(c), FMI3_OK);
    CHECK(fmi3EnterEventMode(c), FMI3_ERROR);
    double t = 0.0;
    for (long k = 1; k <= steps; k++) {
        CHECK(fmi3DoStep(c, t, h, 0, &e, &term, &early, &last), FMI3_OK);
        t = last;
        CHECK(fmi3GetFloat64(c, sample, n_sample, values, n_sample), FMI3_OK);
        print_hex("cs", k, values, n_sample);
    }
    state_t saved = NULL, copy = NULL;
    size_t size = 0;
    CHECK(fmi3GetFMUState(c, &saved), FMI3_OK);
    CHECK(fmi3SerializedFMUStateSize(c, saved, &size), FMI3_OK);
    unsigned char *bytes = malloc(size);
    CHECK(fmi3SerializeFMUState(c, saved, bytes, size), FMI3_OK);
    CHECK(fmi3DoStep(c, t, h, 0, &e, &term, &early, &last), FMI3_OK);
    CHECK(fmi3DeserializeFMUState(c, bytes, size, &copy), FMI3_OK);
    CHECK(fmi3SetFMUState(c, copy), FMI3_OK);
    CHECK(fmi3GetFloat64(c, sample, n_sample, values, n_sample), FMI3_OK);
    print_hex("cs-restored", steps, values, n_sample);
    bytes[size / 2] ^= 1;
    state_t broken = NULL;
    CHECK(fmi3DeserializeFMUState(c, bytes, size, &broken), FMI3_ERROR);
    CHECK(fmi3Terminate(c), FMI3_OK);
    CHECK(fmi3FreeFMUState(c, &saved), FMI3_OK);
    CHECK(fmi3FreeFMUState(c, &copy), FMI3_OK);
    free(bytes);
    fmi3FreeInstance(c);

    /* 2. Model Exchange. */
    if (me) {
        double *x = calloc(nx + nz + 1, sizeof *x), *dx = calloc(nx + 1, sizeof *dx);
        inst_t m = fmi3InstantiateModelExchange("me", token, NULL, 0, 0, NULL, logger);
        if (!m) {
            fprintf(stderr, "fmi3InstantiateModelExchange returned NULL\n");
            return 1;
        }
        CHECK(fmi3SetTime(m, 0.0), FMI3_ERROR);
        CHECK(fmi3EnterInitializationMode(m, 0, 0.0, 0.0, 0, 0.0), FMI3_OK);
        CHECK(fmi3ExitInitializationMode(m), FMI3_OK);
        CHECK(fmi3UpdateDiscreteStates(m, &flags[0], &flags[1], &flags[2], &flags[3], &flags[4],
                                       &next), FMI3_OK);
        if (flags[0] || flags[1] || flags[4]) {
            fprintf(stderr, "fmi3UpdateDiscreteStates asked for more\n");
            failures++;
        }
        CHECK(fmi3EnterContinuousTimeMode(m), FMI3_OK);
        double dt = h / 1024.0, tm = 0.0;
        for (long k = 1; k <= steps * 1024; k++) {
            CHECK(fmi3GetContinuousStates(m, x, nx), FMI3_OK);
            CHECK(fmi3GetContinuousStateDerivatives(m, dx, nx), FMI3_OK);
            for (size_t i = 0; i < nx; i++) x[i] += dt * dx[i];
            tm = k * dt;
            CHECK(fmi3SetTime(m, tm), FMI3_OK);
            CHECK(fmi3SetContinuousStates(m, x, nx), FMI3_OK);
            CHECK(fmi3CompletedIntegratorStep(m, 1, &e, &term), FMI3_OK);
            if (k % 1024 == 0) {
                CHECK(fmi3GetEventIndicators(m, x + nx, nz), FMI3_OK);
                print_hex("me", k / 1024, x, nx + nz);
            }
        }
        CHECK(fmi3EnterEventMode(m), FMI3_OK);
        CHECK(fmi3Terminate(m), FMI3_OK);
        fmi3FreeInstance(m);
        free(x);
        free(dx);
    }
    free(values);
    return finish(lib, failures, "");
}
