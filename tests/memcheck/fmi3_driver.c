/* Memory driver of the FMI 3.0 exports of the FMU binary, for valgrind (scripts/memcheck).
 *
 * Loads the library with dlopen and runs CYCLES life cycles of a model through the fmi3*
 * functions: a refused instantiation (unknown token) and a Scheduled Execution request
 * (NULL); Co-Simulation: instantiate -> a refused doStep (Instantiated) -> an out-of-range
 * set (refused) -> the recorder on -> enterInitializationMode -> exit -> 10 doSteps -> the
 * recorder read as an array, a wrong nValues refused -> getFMUState -> serialize ->
 * deserialize -> setFMUState -> a corrupted state refused -> an Int8 get refused -> reset ->
 * terminate path -> free; Model Exchange: instantiate -> initialize -> updateDiscreteStates ->
 * Continuous-Time Mode -> 20 Euler steps of setTime / setContinuousStates /
 * getContinuousStateDerivatives / getEventIndicators / completedIntegratorStep, a wrong count
 * refused -> getDirectionalDerivative (the column of the state STATE_VR in the row DER_VR;
 * a wrong nSeed, a NaN seed and an unknown that is no derivative refused) -> enterEventMode ->
 * get/set FMU state -> doStep refused -> terminate -> free.
 * Exit status: 0 when every call returned what it should, 1 otherwise.
 *
 * usage: fmi3_driver LIBRARY CYCLES TOKEN NSTATES NINDICATORS RECORDER_VR RECORD_POINCARE_VR
 *        DER_VR STATE_VR
 */
#include <math.h>
#include <dlfcn.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *inst;
typedef int status;
typedef void (*log_t)(void *, status, const char *, const char *);

static unsigned long logged = 0;
static void on_log(void *env, status s, const char *category, const char *message) {
    (void)env; (void)s; (void)category;
    logged += strlen(message) > 0;
}

static void *lib;
static void *sym(const char *name) {
    void *p = dlsym(lib, name);
    if (!p) { fprintf(stderr, "missing %s\n", name); exit(1); }
    return p;
}

static int failures = 0;
#define EXPECT(cond) do { if (!(cond)) { fprintf(stderr, "line %d: %s\n", __LINE__, #cond); failures++; } } while (0)

int main(int argc, char **argv) {
    if (argc != 10) { fprintf(stderr, "usage: fmi3_driver LIBRARY CYCLES TOKEN NSTATES NINDICATORS RECORDER_VR RECORD_POINCARE_VR DER_VR STATE_VR\n"); return 2; }
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 1; }
    int cycles = atoi(argv[2]);
    const char *token = argv[3];
    size_t nx = (size_t)atoi(argv[4]), nz = (size_t)atoi(argv[5]);
    uint32_t recorder = (uint32_t)atoi(argv[6]), record_vr = (uint32_t)atoi(argv[7]);
    uint32_t der_vr = (uint32_t)atoi(argv[8]), state_vr = (uint32_t)atoi(argv[9]);

    inst (*cs_new)(const char *, const char *, const char *, bool, bool, bool, bool,
                   const uint32_t *, size_t, void *, log_t, void *) = sym("fmi3InstantiateCoSimulation");
    inst (*me_new)(const char *, const char *, const char *, bool, bool, void *, log_t) =
        sym("fmi3InstantiateModelExchange");
    inst (*se_new)(const char *, const char *, const char *, bool, bool, void *, log_t,
                   void *, void *, void *) = sym("fmi3InstantiateScheduledExecution");
    void (*free_instance)(inst) = sym("fmi3FreeInstance");
    status (*enter_init)(inst, bool, double, double, bool, double) = sym("fmi3EnterInitializationMode");
    status (*exit_init)(inst) = sym("fmi3ExitInitializationMode");
    status (*terminate)(inst) = sym("fmi3Terminate");
    status (*reset)(inst) = sym("fmi3Reset");
    status (*do_step)(inst, double, double, bool, bool *, bool *, bool *, double *) = sym("fmi3DoStep");
    status (*get_f64)(inst, const uint32_t *, size_t, double *, size_t) = sym("fmi3GetFloat64");
    status (*set_f64)(inst, const uint32_t *, size_t, const double *, size_t) = sym("fmi3SetFloat64");
    status (*set_bool)(inst, const uint32_t *, size_t, const bool *, size_t) = sym("fmi3SetBoolean");
    status (*get_i8)(inst, const uint32_t *, size_t, int8_t *, size_t) = sym("fmi3GetInt8");
    status (*get_state)(inst, void **) = sym("fmi3GetFMUState");
    status (*set_state)(inst, void *) = sym("fmi3SetFMUState");
    status (*free_state)(inst, void **) = sym("fmi3FreeFMUState");
    status (*state_size)(inst, void *, size_t *) = sym("fmi3SerializedFMUStateSize");
    status (*serialize)(inst, void *, uint8_t *, size_t) = sym("fmi3SerializeFMUState");
    status (*deserialize)(inst, const uint8_t *, size_t, void **) = sym("fmi3DeserializeFMUState");
    status (*update)(inst, bool *, bool *, bool *, bool *, bool *, double *) = sym("fmi3UpdateDiscreteStates");
    status (*enter_ct)(inst) = sym("fmi3EnterContinuousTimeMode");
    status (*enter_event)(inst) = sym("fmi3EnterEventMode");
    status (*completed)(inst, bool, bool *, bool *) = sym("fmi3CompletedIntegratorStep");
    status (*set_time)(inst, double) = sym("fmi3SetTime");
    status (*set_x)(inst, const double *, size_t) = sym("fmi3SetContinuousStates");
    status (*get_x)(inst, double *, size_t) = sym("fmi3GetContinuousStates");
    status (*get_dx)(inst, double *, size_t) = sym("fmi3GetContinuousStateDerivatives");
    status (*get_z)(inst, double *, size_t) = sym("fmi3GetEventIndicators");
    status (*directional)(inst, const uint32_t *, size_t, const uint32_t *, size_t,
                          const double *, size_t, double *, size_t) = sym("fmi3GetDirectionalDerivative");

    const uint32_t time_vr = 0;
    double *x = calloc(nx, sizeof *x), *dx = calloc(nx, sizeof *dx), *z = calloc(nz, sizeof *z);
    double samples[128];
    bool a, b, c, d, e;
    double t, last, next;
    for (int k = 0; k < cycles; k++) {
        EXPECT(cs_new("bad", "{no-such-token}", NULL, 0, 0, 0, 0, NULL, 0, NULL, on_log, NULL) == NULL);
        EXPECT(se_new("se", token, NULL, 0, 0, NULL, on_log, NULL, NULL, NULL) == NULL);

        inst s = cs_new("cs", token, NULL, 0, 0, 0, 0, NULL, 0, NULL, on_log, NULL);
        EXPECT(s != NULL);
        if (!s) break;
        EXPECT(do_step(s, 0, 1e-4, 0, &a, &b, &c, &last) == 3);
        double bad = -1.0;
        EXPECT(set_f64(s, &time_vr, 1, &bad, 1) == 3);
        bool on = true;
        EXPECT(set_bool(s, &record_vr, 1, &on, 1) == 0);
        EXPECT(enter_init(s, 0, 0, 0.0, 0, 0) == 0);
        EXPECT(exit_init(s) == 0);
        for (int i = 0; i < 10; i++) {
            EXPECT(do_step(s, i * 1e-4, 1e-4, 0, &a, &b, &c, &last) == 0);
        }
        EXPECT(get_f64(s, &recorder, 1, samples, 128) == 0);
        EXPECT(get_f64(s, &recorder, 1, samples, 127) == 3);
        EXPECT(get_f64(s, &time_vr, 1, &t, 1) == 0);
        void *saved = NULL, *back = NULL;
        size_t size = 0;
        EXPECT(get_state(s, &saved) == 0);
        EXPECT(state_size(s, saved, &size) == 0);
        uint8_t *bytes = malloc(size);
        EXPECT(serialize(s, saved, bytes, size) == 0);
        EXPECT(deserialize(s, bytes, size, &back) == 0);
        EXPECT(set_state(s, back) == 0);
        bytes[size / 2] ^= 1;
        void *corrupt = NULL;
        EXPECT(deserialize(s, bytes, size, &corrupt) == 3 && corrupt == NULL);
        free(bytes);
        EXPECT(free_state(s, &saved) == 0 && saved == NULL);
        EXPECT(free_state(s, &back) == 0 && back == NULL);
        int8_t i8;
        EXPECT(get_i8(s, &time_vr, 1, &i8, 1) == 3);
        EXPECT(terminate(s) == 0);
        EXPECT(reset(s) == 0);
        free_instance(s);

        inst m = me_new("me", token, NULL, 0, 0, NULL, on_log);
        EXPECT(m != NULL);
        if (!m) break;
        EXPECT(enter_init(m, 0, 0, 0.0, 0, 0) == 0);
        EXPECT(exit_init(m) == 0);
        EXPECT(update(m, &a, &b, &c, &d, &e, &next) == 0);
        EXPECT(enter_ct(m) == 0);
        EXPECT(get_x(m, x, nx) == 0);
        t = 0;
        for (int i = 0; i < 20; i++) {
            EXPECT(get_dx(m, dx, nx) == 0);
            for (size_t j = 0; j < nx; j++) x[j] += 1e-6 * dx[j];
            t += 1e-6;
            EXPECT(set_time(m, t) == 0);
            EXPECT(set_x(m, x, nx) == 0);
            EXPECT(get_z(m, z, nz) == 0);
            EXPECT(completed(m, 1, &a, &b) == 0);
        }
        EXPECT(set_x(m, x, nx - 1) == 3);
        double seed[2] = {1.0, NAN}, sensitivity = NAN;
        EXPECT(directional(m, &der_vr, 1, &state_vr, 1, seed, 1, &sensitivity, 1) == 0);
        EXPECT(isfinite(sensitivity));
        EXPECT(directional(m, &der_vr, 1, &state_vr, 1, seed, 2, &sensitivity, 1) == 3);
        EXPECT(directional(m, &der_vr, 1, &state_vr, 1, seed + 1, 1, &sensitivity, 1) == 3);
        EXPECT(directional(m, &state_vr, 1, &state_vr, 1, seed, 1, &sensitivity, 1) == 3);
        EXPECT(enter_event(m) == 0);
        void *ms = NULL;
        EXPECT(get_state(m, &ms) == 0);
        EXPECT(set_state(m, ms) == 0);
        EXPECT(free_state(m, &ms) == 0);
        EXPECT(do_step(m, t, 1e-4, 0, &a, &b, &c, &last) == 3);
        EXPECT(terminate(m) == 0);
        free_instance(m);
    }
    free(x); free(dx); free(z);
    dlclose(lib);
    printf("fmi3_driver: %d cycles, %lu messages logged, %d failures\n", cycles, logged, failures);
    return failures ? 1 : 0;
}
