/* Memory driver of the CombiningGear FMU binary, for valgrind (scripts/memcheck).
 *
 * Loads the packaged shared library with dlopen and runs CYCLES full life cycles of each
 * model given (CombiningGear, and SpurGearPair served by the same binary):
 * instantiate -> setup -> initialize -> doStep x 10 -> getReal -> getFMUstate -> serialize ->
 * deserialize into a second handle -> setFMUstate -> doStep -> free both states -> reset ->
 * re-initialize -> terminate -> freeInstance. Each cycle also takes the refusal paths: an
 * out-of-range set, a set in range refused because it would make a variable non-finite
 * (checked on a copy of the model), a corrupted serialized state, and an accepted set, so
 * the error-logging and copy-and-check paths run too. Then one Model Exchange life cycle
 * of the same model: instantiate (fmi2ModelExchange) -> initialize -> Event Mode ->
 * fmi2NewDiscreteStates -> Continuous-Time Mode -> 20 explicit Euler steps of
 * fmi2SetTime / fmi2SetContinuousStates / fmi2GetDerivatives / fmi2GetEventIndicators /
 * fmi2CompletedIntegratorStep, fmi2GetDirectionalDerivative (and a refused one), a refused non-finite state and a refused wrong count, an event
 * (fmi2EnterEventMode) -> get/set FMU state -> fmi2DoStep refused -> terminate -> free.
 * Exit status: 0 when every call returned what it should, 1 otherwise.
 *
 * usage: driver LIBRARY CYCLES GUID [GUID2]   (GUID of CombiningGear, GUID2 of SpurGearPair)
 */
#include "../c/fmi2_driver.h"

/* Value references of one model: the mesh period, an output, a parameter with its ordinary
 * value, an out-of-range value for it, and a value in range that makes a variable
 * non-finite. */
typedef struct {
    fmi2ValueReference mesh_period, output, param;
    double ordinary, out_of_range;
    fmi2ValueReference overflow_vr;
    double overflow;
    size_t states, indicators; /* Model Exchange */
    fmi2ValueReference phi, der0; /* the mesh phase state; the first derivative */
} model_t;

static const model_t GEAR = {81, 50, 6, 2.6, -1.0, 50, -1e300, 25, 4, 301, 330};   /* m1; delta13 start */
static const model_t SPUR = {30, 20, 1, 0.05, -1.0, 5, 2.2e-308, 3, 2, 40, 41}; /* zeta; omega */

int main(int argc, char **argv) {
    if (argc < 4 || argc > 5) { fprintf(stderr, "usage: %s LIBRARY CYCLES GUID [GUID2]\n", argv[0]); return 2; }
    library_t lib = fmi2_load(argv[1]);
    if (!lib) return 1;
    int cycles = atoi(argv[2]);
    int models = argc - 3;
    for (cycle = 0; cycle < cycles; cycle++) {
      for (int m = 0; m < models; m++) {
        const model_t *md = m == 0 ? &GEAR : &SPUR;
        fmi2Component fmu = fmi2Instantiate("memcheck", 1, argv[3 + m], NULL, &fmi2_callbacks, 0, 0);
        if (!fmu) { fprintf(stderr, "fmi2Instantiate returned NULL (cycle %d)\n", cycle); return 1; }
        EXPECT(fmi2_setup_and_enter(fmu), 0);
        EXPECT(fmi2SetReal(fmu, &md->param, 1, &md->out_of_range), 3);
        EXPECT(fmi2SetReal(fmu, &md->overflow_vr, 1, &md->overflow), 3);
        EXPECT(fmi2SetReal(fmu, &md->param, 1, &md->ordinary), 0);
        EXPECT(fmi2ExitInitializationMode(fmu), 0);
        double h, t = 0.0, d;
        EXPECT(fmi2GetReal(fmu, &md->mesh_period, 1, &h), 0);
        for (int k = 0; k < 10; k++, t += h) EXPECT(fmi2DoStep(fmu, t, h, 1), 0);
        EXPECT(fmi2GetReal(fmu, &md->output, 1, &d), 0);
        fmi2FMUstate saved = NULL, copy = NULL;
        EXPECT(fmi2GetFMUstate(fmu, &saved), 0);
        size_t size = 0;
        char *bytes = NULL;
        EXPECT(fmi2_serialize(fmu, saved, &bytes, &size), 0);
        EXPECT(fmi2DeSerializeFMUstate(fmu, bytes, size, &copy), 0);
        bytes[size / 2] ^= 1; /* corrupted: the checksum no longer matches */
        EXPECT(fmi2DeSerializeFMUstate(fmu, bytes, size, &copy), 3);
        free(bytes);
        EXPECT(fmi2DoStep(fmu, t, h, 1), 0);
        EXPECT(fmi2SetFMUstate(fmu, copy), 0);
        EXPECT(fmi2DoStep(fmu, t, h, 1), 0);
        EXPECT(fmi2FreeFMUstate(fmu, &saved), 0);
        EXPECT(fmi2FreeFMUstate(fmu, &copy), 0);
        EXPECT(fmi2Reset(fmu), 0);
        EXPECT(fmi2_setup_and_enter(fmu), 0);
        EXPECT(fmi2ExitInitializationMode(fmu), 0);
        EXPECT(fmi2DoStep(fmu, 0.0, h, 1), 0);
        EXPECT(fmi2Terminate(fmu), 0);
        fmi2FreeInstance(fmu);

        /* Model Exchange: an importer's explicit Euler steps of a tenth of a mesh period
         * over 2 mesh periods (only the calls matter here, not the accuracy). */
        fmu = fmi2Instantiate("memcheck-me", 0, argv[3 + m], NULL, &fmi2_callbacks, 0, 0);
        if (!fmu) { fprintf(stderr, "fmi2Instantiate (Model Exchange) returned NULL (cycle %d)\n", cycle); return 1; }
        EXPECT(fmi2_setup_and_enter(fmu), 0);
        EXPECT(fmi2SetReal(fmu, &md->param, 1, &md->out_of_range), 3);
        EXPECT(fmi2ExitInitializationMode(fmu), 0);
        fmi2EventInfo info;
        EXPECT(fmi2NewDiscreteStates(fmu, &info), 0);
        EXPECT(fmi2EnterContinuousTimeMode(fmu), 0);
        double x[25], dx[25], z[4], nominal[25];
        int enter = 0, stop = 0;
        EXPECT(fmi2GetNominalsOfContinuousStates(fmu, nominal, md->states), 0);
        EXPECT(fmi2GetContinuousStates(fmu, x, md->states), 0);
        double dt = h / 20.0;
        t = 0.0;
        for (int k = 0; k < 20; k++) {
            EXPECT(fmi2GetDerivatives(fmu, dx, md->states), 0);
            for (size_t i = 0; i < md->states; i++) x[i] += dt * dx[i];
            t += dt;
            EXPECT(fmi2SetTime(fmu, t), 0);
            EXPECT(fmi2SetContinuousStates(fmu, x, md->states), 0);
            EXPECT(fmi2GetEventIndicators(fmu, z, md->indicators), 0);
            EXPECT(fmi2CompletedIntegratorStep(fmu, 1, &enter, &stop), 0);
        }
        /* The Jacobian: every derivative by the phase, and a refused unknown. */
        {
            fmi2ValueReference unknowns[25], bad = md->param;
            double seed = 1.0, column[25];
            for (size_t i = 0; i < md->states; i++) unknowns[i] = md->der0 + (fmi2ValueReference)i;
            EXPECT(fmi2GetDirectionalDerivative(fmu, unknowns, md->states, &md->phi, 1, &seed, column), 0);
            EXPECT(fmi2GetDirectionalDerivative(fmu, &bad, 1, &md->phi, 1, &seed, column), 3);
        }
        double keep = x[0];
        x[0] = 0.0 / 0.0; /* NaN: refused, nothing changes */
        EXPECT(fmi2SetContinuousStates(fmu, x, md->states), 3);
        x[0] = keep;
        EXPECT(fmi2GetDerivatives(fmu, dx, md->states - 1), 3);
        EXPECT(fmi2EnterEventMode(fmu), 0);
        EXPECT(fmi2NewDiscreteStates(fmu, &info), 0);
        fmi2FMUstate me_state = NULL;
        EXPECT(fmi2GetFMUstate(fmu, &me_state), 0);
        EXPECT(fmi2EnterContinuousTimeMode(fmu), 0);
        EXPECT(fmi2SetFMUstate(fmu, me_state), 0);
        EXPECT(fmi2FreeFMUstate(fmu, &me_state), 0);
        EXPECT(fmi2DoStep(fmu, t, h, 1), 3); /* a Co-Simulation function: illegal */
        EXPECT(fmi2Terminate(fmu), 0);
        fmi2FreeInstance(fmu);
      }
    }
    printf("memcheck driver: %d cycles of %d model(s), %lu log messages\n", cycles, models, messages);
    close_library(lib);
    return 0;
}
