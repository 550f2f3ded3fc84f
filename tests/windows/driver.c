/* Platform check of a packaged FMU binary: one C source, built natively with gcc (dlopen,
 * loads binaries/linux64/<id>.so) and cross-compiled with MinGW-w64 (LoadLibrary, loads
 * binaries/win64/<id>.dll, run under Wine), so the two platforms' outputs can be compared
 * line by line (tests/windows/test_win64.py).
 *
 * usage: driver LIBRARY SPEC
 *
 * SPEC is a text file written by the test from the FMU's modelDescription.xml, one item a line:
 *   guid GUID                 the instantiation token
 *   steps N                   communication steps of the life cycle
 *   step_vr VR | step H       the step size: read from Real VR after initialization, or H s
 *   sample VR...              Real outputs printed (as the hex of their bits) after every step
 *   all VR...                 every Real output: hashed (FNV-1a of their bits) after every step
 *   bad VR VALUE              a Real parameter and a value outside its range
 *
 * What it does, each call checked against the status it must return:
 *   1. instantiate; doStep before initialization (illegal call sequence -> fmi2Error and a
 *      log message); setupExperiment; enter initialization; the out-of-range set ->
 *      fmi2Error and a log message naming the value reference's variable; exit
 *      initialization; a doStep at a wrong communication point -> fmi2Error;
 *   2. N doSteps of the step size, printing "s K HEX... HASH" after each;
 *   3. FMU state: get, serialize, R more steps (printed "r K ..."), deserialize, set, the
 *      same R steps again (must give the same bits), a second instance set to the
 *      deserialized state (same bits again), a corrupted serialization -> fmi2Error;
 *   4. terminate and free both instances, free the states, unload the library.
 * Log messages are printed as "log STATUS CATEGORY: MESSAGE". Exit status 0 when every call
 * returned what it should and the state round trips gave the same bits, else 1.
 */
#include <inttypes.h>
#include <stdint.h>

#include "../c/fmi2_driver.h"
#include "platform_check.h"

/* The specification read from the SPEC file. */
typedef struct {
    char guid[256];
    long steps;
    int step_from_vr;
    fmi2ValueReference step_vr;
    double step;
    fmi2ValueReference *sample, *all;
    size_t n_sample, n_all;
    fmi2ValueReference bad_vr;
    double bad;
    int have_bad;
} spec_t;

static int read_vrs(char *rest, fmi2ValueReference **out, size_t *n) {
    size_t cap = 16;
    *out = malloc(cap * sizeof **out);
    *n = 0;
    for (char *tok = strtok(rest, " \t\r\n"); tok; tok = strtok(NULL, " \t\r\n")) {
        if (*n == cap) {
            cap *= 2;
            *out = realloc(*out, cap * sizeof **out);
        }
        (*out)[(*n)++] = (fmi2ValueReference)strtoul(tok, NULL, 10);
    }
    return *n > 0;
}

static int read_spec(const char *path, spec_t *spec) {
    FILE *f = fopen(path, "r");
    if (!f) { fprintf(stderr, "cannot open %s\n", path); return 0; }
    memset(spec, 0, sizeof *spec);
    size_t cap = 1 << 16;
    char *line = malloc(cap);
    int ok = 1;
    while (ok && fgets(line, (int)cap, f)) {
        size_t len = strlen(line);
        while (len == cap - 1 && line[len - 1] != '\n') { /* a long line: read the rest */
            cap *= 2;
            line = realloc(line, cap);
            if (!fgets(line + len, (int)(cap - len), f)) break;
            len = strlen(line);
        }
        char key[32];
        int used = 0;
        if (sscanf(line, "%31s %n", key, &used) != 1) continue;
        char *rest = line + used;
        if (!strcmp(key, "guid")) ok = sscanf(rest, "%255s", spec->guid) == 1;
        else if (!strcmp(key, "steps")) ok = sscanf(rest, "%ld", &spec->steps) == 1;
        else if (!strcmp(key, "step_vr")) { spec->step_from_vr = 1; ok = sscanf(rest, "%u", &spec->step_vr) == 1; }
        else if (!strcmp(key, "step")) ok = sscanf(rest, "%lf", &spec->step) == 1;
        else if (!strcmp(key, "sample")) ok = read_vrs(rest, &spec->sample, &spec->n_sample);
        else if (!strcmp(key, "all")) ok = read_vrs(rest, &spec->all, &spec->n_all);
        else if (!strcmp(key, "bad")) { spec->have_bad = 1; ok = sscanf(rest, "%u %lf", &spec->bad_vr, &spec->bad) == 2; }
        else { fprintf(stderr, "spec: unknown key %s\n", key); ok = 0; }
    }
    free(line);
    fclose(f);
    if (ok && (!spec->guid[0] || spec->steps <= 0 || !spec->n_sample || !spec->n_all)) {
        fprintf(stderr, "spec: guid, steps, sample and all are required\n");
        ok = 0;
    }
    return ok;
}

/* Prints "TAG K HEX... HASH" for the outputs after step K; returns the line's hash of every
 * Real output, the sampled ones into row (n_sample values). */
static uint64_t sample_line(get_real_t get, fmi2Component c, const spec_t *spec, double *buffer,
                            const char *tag, long k, double *row) {
    uint64_t hash = 1469598103934665603ULL;
    TALLY(get(c, spec->all, spec->n_all, buffer), FMI_OK);
    for (size_t i = 0; i < spec->n_all; i++) {
        uint64_t u = bits(buffer[i]);
        for (int b = 0; b < 8; b++) {
            hash ^= (u >> (8 * b)) & 0xff;
            hash *= 1099511628211ULL;
        }
    }
    TALLY(get(c, spec->sample, spec->n_sample, row), FMI_OK);
    print_bits(tag, k, row, spec->n_sample);
    printf(" %016" PRIx64 "\n", hash);
    return hash;
}

int main(int argc, char **argv) {
    if (argc != 3) { fprintf(stderr, "usage: %s LIBRARY SPEC\n", argv[0]); return 2; }
    spec_t spec;
    if (!read_spec(argv[2], &spec)) return 2;
    library_t lib = fmi2_load(argv[1]);
    if (!lib) return 1;
    fmi2_echo_log = 1;
    printf("version %s types %s\n", fmi2GetVersion(), fmi2GetTypesPlatform());

    double *buffer = malloc(spec.n_all * sizeof *buffer);
    double *row = malloc(spec.n_sample * sizeof *row);
    fmi2Component a = fmi2Instantiate("a", 1, spec.guid, NULL, &fmi2_callbacks, 0, 0);
    if (!a) { fprintf(stderr, "fmi2Instantiate returned NULL\n"); return 1; }

    /* 1. Life cycle with the refusals. */
    unsigned long before = messages;
    TALLY(fmi2DoStep(a, 0.0, 1e-3, 1), FMI_ERROR); /* not initialized yet */
    if (messages == before) { fprintf(stderr, "the illegal doStep logged nothing\n"); failures++; }
    TALLY(fmi2_setup_and_enter(a), FMI_OK);
    if (spec.have_bad) {
        before = messages;
        TALLY(fmi2SetReal(a, &spec.bad_vr, 1, &spec.bad), FMI_ERROR);
        if (messages == before) { fprintf(stderr, "the out-of-range set logged nothing\n"); failures++; }
    }
    TALLY(fmi2ExitInitializationMode(a), FMI_OK);
    double h = spec.step, t = 0.0;
    if (spec.step_from_vr) TALLY(fmi2GetReal(a, &spec.step_vr, 1, &h), FMI_OK);
    printf("step %016" PRIx64 "\n", bits(h));
    before = messages;
    TALLY(fmi2DoStep(a, t + h, h, 1), FMI_ERROR); /* a wrong communication point */
    if (messages == before) { fprintf(stderr, "the misplaced doStep logged nothing\n"); failures++; }

    /* 2. The samples. */
    for (long k = 1; k <= spec.steps; k++) {
        TALLY(fmi2DoStep(a, t, h, 1), FMI_OK);
        t += h;
        sample_line(fmi2GetReal, a, &spec, buffer, "s", k, row);
    }

    /* 3. FMU state round trips. */
    enum { R = 20 };
    uint64_t first[R], again[R], other[R];
    fmi2FMUstate saved = NULL, restored = NULL, copied = NULL;
    TALLY(fmi2GetFMUstate(a, &saved), FMI_OK);
    size_t size = 0;
    char *bytes = NULL;
    TALLY(fmi2_serialize(a, saved, &bytes, &size), FMI_OK);
    printf("state %zu bytes\n", size);
    double t_saved = t;
    for (int k = 0; k < R; k++, t += h) {
        TALLY(fmi2DoStep(a, t, h, 1), FMI_OK);
        first[k] = sample_line(fmi2GetReal, a, &spec, buffer, "r", k + 1, row);
    }
    TALLY(fmi2DeSerializeFMUstate(a, bytes, size, &restored), FMI_OK);
    TALLY(fmi2SetFMUstate(a, restored), FMI_OK);
    t = t_saved;
    for (int k = 0; k < R; k++, t += h) {
        TALLY(fmi2DoStep(a, t, h, 1), FMI_OK);
        again[k] = sample_line(fmi2GetReal, a, &spec, buffer, "q", k + 1, row);
    }
    fmi2Component b = fmi2Instantiate("b", 1, spec.guid, NULL, &fmi2_callbacks, 0, 0);
    if (!b) { fprintf(stderr, "the second fmi2Instantiate returned NULL\n"); return 1; }
    TALLY(fmi2_setup_and_enter(b), FMI_OK);
    TALLY(fmi2ExitInitializationMode(b), FMI_OK);
    TALLY(fmi2DeSerializeFMUstate(b, bytes, size, &copied), FMI_OK);
    TALLY(fmi2SetFMUstate(b, copied), FMI_OK);
    t = t_saved;
    for (int k = 0; k < R; k++, t += h) {
        TALLY(fmi2DoStep(b, t, h, 1), FMI_OK);
        other[k] = sample_line(fmi2GetReal, b, &spec, buffer, "b", k + 1, row);
    }
    if (memcmp(first, again, sizeof first) || memcmp(first, other, sizeof first)) {
        fprintf(stderr, "the restored state did not give the same bits\n");
        failures++;
    }
    if (size > 0) {
        fmi2FMUstate corrupt = NULL;
        bytes[size / 2] ^= 1;
        before = messages;
        TALLY(fmi2DeSerializeFMUstate(a, bytes, size, &corrupt), FMI_ERROR);
        if (messages == before) { fprintf(stderr, "the corrupted state logged nothing\n"); failures++; }
    }
    free(bytes);

    /* 4. The end of the life cycle. */
    TALLY(fmi2FreeFMUstate(a, &saved), FMI_OK);
    TALLY(fmi2FreeFMUstate(a, &restored), FMI_OK);
    TALLY(fmi2FreeFMUstate(b, &copied), FMI_OK);
    TALLY(fmi2Terminate(a), FMI_OK);
    TALLY(fmi2Terminate(b), FMI_OK);
    fmi2FreeInstance(a);
    fmi2FreeInstance(b);
    free(buffer);
    free(row);
    free(spec.sample);
    free(spec.all);
    char more[64];
    snprintf(more, sizeof more, ", %lu log message(s)", messages);
    return finish(lib, failures, more);
}
