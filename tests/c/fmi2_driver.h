/* What the C drivers of the packaged FMU binaries share (tests/memcheck/driver.c,
 * tests/partners/driver.c, tests/windows/driver.c): the FMI 2.0 types they call with, the
 * library loading (library.h), one function pointer per fmi2* function, a logger that
 * counts the messages, and the status check of a call.
 *
 * One header, included by exactly one source file of each driver: everything is static.
 */
#ifndef FMI2_DRIVER_H
#define FMI2_DRIVER_H

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "library.h"

typedef void *fmi2Component;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef int fmi2Status; /* fmi2OK = 0, fmi2Warning, fmi2Discard, fmi2Error = 3 */
enum { FMI_OK = 0, FMI_ERROR = 3 };
enum { FMI_MODEL_EXCHANGE = 0, FMI_CO_SIMULATION = 1 };
typedef struct {
    void (*logger)(void *, const char *, fmi2Status, const char *, const char *, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, fmi2Status);
    void *componentEnvironment;
} fmi2CallbackFunctions;
typedef struct {
    int newDiscreteStatesNeeded, terminateSimulation, nominalsOfContinuousStatesChanged,
        valuesOfContinuousStatesChanged, nextEventTimeDefined;
    double nextEventTime;
} fmi2EventInfo;

typedef const char *(*string_fn)(void);
typedef fmi2Component (*instantiate_t)(const char *, int, const char *, const char *,
                                       const fmi2CallbackFunctions *, int, int);
typedef void (*component_fn)(fmi2Component);
typedef fmi2Status (*status_fn)(fmi2Component);
typedef fmi2Status (*setup_t)(fmi2Component, int, double, double, int, double);
typedef fmi2Status (*do_step_t)(fmi2Component, double, double, int);
typedef fmi2Status (*get_real_t)(fmi2Component, const fmi2ValueReference *, size_t, double *);
typedef fmi2Status (*set_real_t)(fmi2Component, const fmi2ValueReference *, size_t, const double *);
typedef fmi2Status (*state_out_t)(fmi2Component, fmi2FMUstate *);
typedef fmi2Status (*state_in_t)(fmi2Component, fmi2FMUstate);
typedef fmi2Status (*state_size_t)(fmi2Component, fmi2FMUstate, size_t *);
typedef fmi2Status (*serialize_t)(fmi2Component, fmi2FMUstate, char *, size_t);
typedef fmi2Status (*deserialize_t)(fmi2Component, const char *, size_t, fmi2FMUstate *);
typedef fmi2Status (*new_discrete_states_t)(fmi2Component, fmi2EventInfo *);
typedef fmi2Status (*completed_t)(fmi2Component, int, int *, int *);
typedef fmi2Status (*set_time_t)(fmi2Component, double);
typedef fmi2Status (*set_states_t)(fmi2Component, const double *, size_t);
typedef fmi2Status (*vector_t)(fmi2Component, double *, size_t);
typedef fmi2Status (*directional_t)(fmi2Component, const fmi2ValueReference *, size_t,
                                    const fmi2ValueReference *, size_t, const double *, double *);

/* The functions the drivers call, each named as the library exports it (X-macro: type,
 * name). */
#define FMI2_FUNCTIONS(X)                                  \
    X(string_fn, fmi2GetVersion)                           \
    X(string_fn, fmi2GetTypesPlatform)                     \
    X(instantiate_t, fmi2Instantiate)                      \
    X(component_fn, fmi2FreeInstance)                      \
    X(setup_t, fmi2SetupExperiment)                        \
    X(status_fn, fmi2EnterInitializationMode)              \
    X(status_fn, fmi2ExitInitializationMode)               \
    X(status_fn, fmi2Terminate)                            \
    X(status_fn, fmi2Reset)                                \
    X(do_step_t, fmi2DoStep)                               \
    X(get_real_t, fmi2GetReal)                             \
    X(set_real_t, fmi2SetReal)                             \
    X(state_out_t, fmi2GetFMUstate)                        \
    X(state_in_t, fmi2SetFMUstate)                         \
    X(state_out_t, fmi2FreeFMUstate)                       \
    X(state_size_t, fmi2SerializedFMUstateSize)            \
    X(serialize_t, fmi2SerializeFMUstate)                  \
    X(deserialize_t, fmi2DeSerializeFMUstate)              \
    X(status_fn, fmi2EnterEventMode)                       \
    X(new_discrete_states_t, fmi2NewDiscreteStates)        \
    X(status_fn, fmi2EnterContinuousTimeMode)              \
    X(completed_t, fmi2CompletedIntegratorStep)            \
    X(set_time_t, fmi2SetTime)                             \
    X(set_states_t, fmi2SetContinuousStates)               \
    X(vector_t, fmi2GetContinuousStates)                   \
    X(vector_t, fmi2GetDerivatives)                        \
    X(vector_t, fmi2GetEventIndicators)                    \
    X(vector_t, fmi2GetNominalsOfContinuousStates)         \
    X(directional_t, fmi2GetDirectionalDerivative)

#define FMI2_DECLARE(type, name) static type name;
FMI2_FUNCTIONS(FMI2_DECLARE)
#undef FMI2_DECLARE

/* Opens the library at `path` and finds every function of FMI2_FUNCTIONS in it; says what
 * failed on stderr and returns NULL if anything did. */
static inline library_t fmi2_load(const char *path) {
    library_t lib = open_library(path);
    if (!lib) {
        print_load_error(path);
        return NULL;
    }
#define FMI2_FIND(type, name)                                                    \
    name = (type)symbol(lib, #name);                                             \
    if (!name) {                                                                 \
        fprintf(stderr, "the library exports no %s\n", #name);                   \
        close_library(lib);                                                      \
        return NULL;                                                             \
    }
    FMI2_FUNCTIONS(FMI2_FIND)
#undef FMI2_FIND
    return lib;
}

/* The logger: counts the messages and keeps the last one; with fmi2_echo_log set it also
 * prints each as "log STATUS CATEGORY: MESSAGE". */
static unsigned long messages = 0;
static char last_message[2048];
static int fmi2_echo_log = 0;

static inline void logger(void *env, const char *name, fmi2Status status, const char *category,
                          const char *format, ...) {
    va_list args;
    (void)env; (void)name;
    va_start(args, format);
    vsnprintf(last_message, sizeof last_message, format, args);
    va_end(args);
    messages++;
    if (fmi2_echo_log) printf("log %d %s: %s\n", status, category ? category : "", last_message);
}

static const fmi2CallbackFunctions fmi2_callbacks = {logger, NULL, NULL, NULL, NULL};

/* The life cycle running (0, 1, ...), named by the failure messages; the checks failed. */
static int cycle = 0;
static int failures = 0;

/* Whether a call returned `want`; if not, says so on stderr (the call, the line, the cycle)
 * and counts a failure. */
static inline int fmi2_expect(fmi2Status got, fmi2Status want, const char *call, int line) {
    if (got == want) return 1;
    fprintf(stderr, "line %d: %s returned %d, expected %d (cycle %d)\n", line, call, got,
            (int)want, cycle);
    failures++;
    return 0;
}

/* A call that must return `want`: the enclosing function returns 1 if it does not. */
#define EXPECT(call, want) do { if (!fmi2_expect((call), (want), #call, __LINE__)) return 1; } while (0)
/* A call that must return `want`: counted in `failures` if it does not, and the driver
 * goes on. */
#define TALLY(call, want) ((void)fmi2_expect((call), (want), #call, __LINE__))
/* A condition that must hold: the enclosing function returns 1 after the message if not. */
#define CHECK(cond, ...) do { if (!(cond)) { fprintf(stderr, __VA_ARGS__); fprintf(stderr, " (cycle %d)\n", cycle); return 1; } } while (0)

/* fmi2SetupExperiment (no tolerance, start 0, no stop time) and fmi2EnterInitializationMode:
 * the first status that is not fmi2OK, or fmi2OK. */
static inline fmi2Status fmi2_setup_and_enter(fmi2Component c) {
    fmi2Status s = fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0);
    return s != FMI_OK ? s : fmi2EnterInitializationMode(c);
}

/* Serializes the FMU state `state` of `c` into a new buffer *bytes of *size bytes (at least
 * one byte allocated; the caller frees it): the first status that is not fmi2OK, or fmi2OK. */
static inline fmi2Status fmi2_serialize(fmi2Component c, fmi2FMUstate state, char **bytes,
                                        size_t *size) {
    *bytes = NULL;
    *size = 0;
    fmi2Status s = fmi2SerializedFMUstateSize(c, state, size);
    if (s != FMI_OK) return s;
    *bytes = malloc(*size ? *size : 1);
    if (!*bytes) return FMI_ERROR;
    return fmi2SerializeFMUstate(c, state, *bytes, *size);
}

/* One Real set: the status. */
static inline fmi2Status set1(fmi2Component c, fmi2ValueReference vr, double x) {
    return fmi2SetReal(c, &vr, 1, &x);
}

#endif
