/* C driver of the drivetrain partner FMUs (Motor, Load, Shaft), outside any Python process.
 *
 * Loads one packaged binary (binaries/linux64/<Model>.so of the FMU) with dlopen and runs
 * CYCLES life cycles of its model: instantiate -> setup -> refused sets (out of range; a set
 * in range that would make an output non-finite) -> parameters -> initialize -> steps with a
 * known answer -> refused calls (a fixed parameter after initialization, a step from the
 * wrong time) -> getFMUstate -> serialize -> deserialize -> step -> setFMUstate -> the same
 * step again, bit-identical -> corrupted state refused -> reset -> re-initialize -> step ->
 * terminate -> freeInstance; then a Model Exchange life cycle: Load's (no continuous states;
 * run_load_model_exchange), and, given their number of continuous states STATES, Motor's and
 * Shaft's (the same known answers integrated by Runge-Kutta; run_model_exchange). The known
 * answers:
 *
 *   Load:  TL = T0 + c1 w + c2 w|w| at T0 = 100, c1 = 0.5, c2 = 0.01 for w = 20, -30;
 *   Motor: at the set-point the torque holds; with the shaft 10 rad/s below it the torque
 *          follows the lagged PI command a + b t - b T_lag + (T0 - a + b T_lag) e^(-t/T_lag),
 *          a = Kp e + T0, b = Ki e;
 *   Shaft: clamped (w_b = 0, T_a = 0) and released from the twist phi0, after half a damped
 *          period pi/wd the twist is -phi0 exp(-zeta wn pi/wd); W_a - W_b = dE + E_d.
 *
 * usage: driver LIBRARY GUID Motor|Load|Shaft CYCLES [STATES]
 * Prints the measured figures of the last cycle; exit status 0 when every call returned what
 * it should and every answer is within its tolerance, 1 otherwise.
 */
#include <math.h>

#include "../c/fmi2_driver.h"

static double get1(fmi2Component c, fmi2ValueReference vr) {
    double x = NAN;
    if (fmi2GetReal(c, &vr, 1, &x) != 0) return NAN;
    return x;
}

/* Value references (the tables in src/partners/). */
enum { M_WSTART = 1, M_WEND, M_TRS, M_TRE, M_KP, M_KI, M_TLAG, M_TMAX, M_W = 20, M_T = 30, M_WREF, M_I };
enum { L_T0 = 1, L_C1, L_C2, L_W = 10, L_TL = 20 };
enum { S_JA = 1, S_K, S_D, S_TA = 10, S_WB, S_WA = 20, S_PHI, S_THETA, S_TB, S_E, S_ES, S_ED, S_WKA, S_WKB, S_WN = 40, S_ZETA };

/* The known answers, shared by the Co-Simulation and the Model Exchange cycles. Motor: the
 * default PI gains and lag; at the set-point (100 rad/s) with torque T0, then the shaft E
 * rad/s below it. Shaft: released from the twist PHI0 with both ends at rest. */
enum { MOTOR_SET_POINT = 100 };
static const double MOTOR_KP = 2.0, MOTOR_KI = 40.0, MOTOR_LAG = 2e-3, MOTOR_T0 = 400.0,
                    MOTOR_E = 10.0, SHAFT_PHI0 = 0.01;

static int motor_at_set_point(fmi2Component c) {
    EXPECT(set1(c, M_WSTART, MOTOR_SET_POINT), 0);
    EXPECT(set1(c, M_WEND, MOTOR_SET_POINT), 0);
    EXPECT(set1(c, M_W, MOTOR_SET_POINT), 0);
    EXPECT(set1(c, M_T, MOTOR_T0), 0);
    return 0;
}

/* The lagged PI torque s seconds after the speed fell by MOTOR_E [N.m]. */
static double motor_torque(double s) {
    double a = MOTOR_KP * MOTOR_E + MOTOR_T0, b = MOTOR_KI * MOTOR_E;
    return a + b * s - b * MOTOR_LAG + (MOTOR_T0 - a + b * MOTOR_LAG) * exp(-s / MOTOR_LAG);
}

static int shaft_released(fmi2Component c) {
    EXPECT(set1(c, S_TA, 0.0), 0);
    EXPECT(set1(c, S_WB, 0.0), 0);
    EXPECT(set1(c, S_WA, 0.0), 0);
    EXPECT(set1(c, S_PHI, SHAFT_PHI0), 0);
    return 0;
}

/* The shaft's half damped period pi/wd [s] and its twist then [rad]. */
static double shaft_half_period(fmi2Component c, double *twist) {
    double wn = get1(c, S_WN), zeta = get1(c, S_ZETA);
    double half = M_PI / (wn * sqrt(1.0 - zeta * zeta));
    *twist = -SHAFT_PHI0 * exp(-zeta * wn * half);
    return half;
}

/* The model's part of a cycle after fmi2EnterInitializationMode: refusals, parameters,
 * initialization and the known answer. *t is the time reached, *h a step for what follows,
 * *probe the output compared after the state round trip, *fixed a fixed parameter. */
static int run_model(fmi2Component c, const char *model, double *t, double *h,
                     fmi2ValueReference *probe, fmi2ValueReference *fixed, int report) {
    *t = 0.0;
    if (strcmp(model, "Load") == 0) {
        EXPECT(set1(c, L_C2, 1e8), 3);                 /* outside [-1e7, 1e7] */
        EXPECT(set1(c, L_W, 1e200), 3);                /* TL would be +inf */
        EXPECT(set1(c, L_T0, 100.0), 0);
        EXPECT(set1(c, L_C1, 0.5), 0);
        EXPECT(set1(c, L_C2, 0.01), 0);
        EXPECT(set1(c, L_W, 20.0), 0);
        EXPECT(fmi2ExitInitializationMode(c), 0);
        double worst = 0.0, ws[2] = {20.0, -30.0};
        *h = 1e-3;
        for (int k = 0; k < 2; k++) {
            EXPECT(set1(c, L_W, ws[k]), 0);
            EXPECT(fmi2DoStep(c, *t, *h, 1), 0);
            *t += *h;
            double want = 100.0 + 0.5 * ws[k] + 0.01 * ws[k] * fabs(ws[k]);
            worst = fmax(worst, fabs(get1(c, L_TL) - want));
        }
        if (report) printf("Load: largest |TL - (T0 + c1 w + c2 w|w|)| = %.3g N.m\n", worst);
        CHECK(worst <= 1e-12, "Load: TL off by %g N.m", worst);
        *probe = L_TL;
        *fixed = L_T0;
        return 0;
    }
    if (strcmp(model, "Motor") == 0) {
        EXPECT(set1(c, M_TLAG, 0.0), 3);               /* (0, inf) */
        EXPECT(set1(c, M_TMAX, -1.0), 3);
        if (motor_at_set_point(c)) return 1;
        EXPECT(fmi2ExitInitializationMode(c), 0);
        *h = 1e-3;
        for (int k = 0; k < 5; k++, *t += *h) EXPECT(fmi2DoStep(c, *t, *h, 1), 0);
        CHECK(get1(c, M_T) == MOTOR_T0, "Motor: at the set-point T = %.17g, not %g", get1(c, M_T),
              MOTOR_T0);
        EXPECT(set1(c, M_W, MOTOR_SET_POINT - MOTOR_E), 0);
        double worst = 0.0;
        for (int k = 1; k <= 20; k++) {
            EXPECT(fmi2DoStep(c, *t, *h, 1), 0);
            *t += *h;
            worst = fmax(worst, fabs(get1(c, M_T) - motor_torque(k * *h)));
        }
        if (report) printf("Motor: largest |T - lagged PI answer| = %.3g N.m over 20 ms\n", worst);
        CHECK(worst < 5e-5, "Motor: T off the analytic answer by %g N.m", worst);
        *probe = M_T;
        *fixed = M_KP;
        return 0;
    }
    if (strcmp(model, "Shaft") == 0) {
        EXPECT(set1(c, S_K, -1.0), 3);                 /* (0, 1e9] */
        EXPECT(set1(c, S_WA, 1e200), 3);               /* the energy would be +inf */
        if (shaft_released(c)) return 1;
        EXPECT(fmi2ExitInitializationMode(c), 0);
        double wn = get1(c, S_WN), zeta = get1(c, S_ZETA), want;
        double half = shaft_half_period(c, &want);
        double e0 = get1(c, S_E);
        *h = half / 50.0;
        for (int k = 0; k < 50; k++, *t += *h) EXPECT(fmi2DoStep(c, *t, *h, 1), 0);
        double phi = get1(c, S_PHI);
        double balance = get1(c, S_WKA) - get1(c, S_WKB) - (get1(c, S_E) - e0) - get1(c, S_ED);
        if (report)
            printf("Shaft: wn = %.9g rad/s, zeta = %.6g; phi(pi/wd) = %.9g rad (analytic %.9g), "
                   "energy balance %.3g J of E0 = %.6g J\n", wn, zeta, phi, want, balance, e0);
        CHECK(fabs(phi - want) < 1e-7 * SHAFT_PHI0, "Shaft: phi(pi/wd) = %.12g, analytic %.12g", phi, want);
        CHECK(fabs(balance) < 1e-6 * e0, "Shaft: energy balance off by %g J", balance);
        *probe = S_PHI;
        *fixed = S_K;
        return 0;
    }
    fprintf(stderr, "unknown model %s\n", model);
    return 2;
}

/* Load in Model Exchange (no continuous states): instantiate -> the parameters -> initialize
 * -> newDiscreteStates -> Continuous-Time Mode -> for w = 20, -30: setTime, setReal w,
 * getContinuousStates / getDerivatives / getNominals / getEventIndicators of length 0
 * (NULL arrays), setContinuousStates of length 0, completedIntegratorStep, the torque
 * against the curve -> refused: a state vector of length 1, a non-finite input,
 * fmi2GetDirectionalDerivative (not provided), fmi2DoStep (Co-Simulation) -> get/set FMU
 * state -> event mode -> terminate -> free. */
static int run_load_model_exchange(const char *guid, int report) {
    fmi2Component c = fmi2Instantiate("load-me", 0, guid, NULL, &fmi2_callbacks, 0, 0);
    CHECK(c != NULL, "Load: fmi2Instantiate(fmi2ModelExchange) returned NULL");
    EXPECT(fmi2_setup_and_enter(c), 0);
    EXPECT(set1(c, L_T0, 100.0), 0);
    EXPECT(set1(c, L_C1, 0.5), 0);
    EXPECT(set1(c, L_C2, 0.01), 0);
    EXPECT(fmi2ExitInitializationMode(c), 0);
    fmi2EventInfo info;
    EXPECT(fmi2NewDiscreteStates(c, &info), 0);
    CHECK(!info.newDiscreteStatesNeeded && !info.nextEventTimeDefined, "Load: an event asked for");
    EXPECT(fmi2EnterContinuousTimeMode(c), 0);
    double worst = 0.0, ws[2] = {20.0, -30.0}, one = 0.0;
    int enter = 7, terminate = 7;
    for (int k = 0; k < 2; k++) {
        EXPECT(fmi2SetTime(c, (k + 1) * 1e-3), 0);
        EXPECT(set1(c, L_W, ws[k]), 0);
        EXPECT(fmi2GetContinuousStates(c, NULL, 0), 0);
        EXPECT(fmi2GetDerivatives(c, NULL, 0), 0);
        EXPECT(fmi2GetNominalsOfContinuousStates(c, NULL, 0), 0);
        EXPECT(fmi2GetEventIndicators(c, NULL, 0), 0);
        EXPECT(fmi2SetContinuousStates(c, NULL, 0), 0);
        EXPECT(fmi2CompletedIntegratorStep(c, 1, &enter, &terminate), 0);
        CHECK(!enter && !terminate, "Load: completedIntegratorStep asked for an event or the end");
        double want = 100.0 + 0.5 * ws[k] + 0.01 * ws[k] * fabs(ws[k]);
        worst = fmax(worst, fabs(get1(c, L_TL) - want));
    }
    if (report) printf("Load (Model Exchange): largest |TL - (T0 + c1 w + c2 w|w|)| = %.3g N.m\n", worst);
    CHECK(worst <= 1e-12, "Load (Model Exchange): TL off by %g N.m", worst);
    EXPECT(fmi2SetContinuousStates(c, &one, 1), 3);
    EXPECT(fmi2GetDerivatives(c, &one, 1), 3);
    EXPECT(set1(c, L_W, 1e200), 3);                   /* TL would be +inf */
    fmi2ValueReference tl = L_TL, w = L_W;
    double seed = 1.0, out = 0.0;
    EXPECT(fmi2GetDirectionalDerivative(c, &tl, 1, &w, 1, &seed, &out), 3);
    EXPECT(fmi2DoStep(c, 2e-3, 1e-3, 1), 3);
    fmi2FMUstate saved = NULL;
    EXPECT(fmi2GetFMUstate(c, &saved), 0);
    EXPECT(set1(c, L_W, 55.0), 0);
    EXPECT(fmi2SetFMUstate(c, saved), 0);
    CHECK(get1(c, L_TL) == 100.0 - 15.0 - 9.0, "Load: the restored state gave TL = %.17g", get1(c, L_TL));
    EXPECT(fmi2FreeFMUstate(c, &saved), 0);
    EXPECT(fmi2EnterEventMode(c), 0);
    EXPECT(fmi2Terminate(c), 0);
    fmi2FreeInstance(c);
    return 0;
}

/* The classic Runge-Kutta method through the Model Exchange calls: `steps` steps of `h` from
 * time t of the instance's nx continuous states (fmi2SetTime, fmi2SetContinuousStates,
 * fmi2GetDerivatives at each stage; fmi2CompletedIntegratorStep after each step). */
enum { NX_MAX = 8 };
static int runge_kutta(fmi2Component c, size_t nx, double t, double h, int steps) {
    static const double node[4] = {0.0, 0.5, 0.5, 1.0};
    double x[NX_MAX], y[NX_MAX], k[4][NX_MAX];
    int enter = 7, terminate = 7;
    CHECK(nx <= NX_MAX, "%zu states: more than the driver holds", nx);
    EXPECT(fmi2GetContinuousStates(c, x, nx), 0);
    for (int s = 0; s < steps; s++) {
        for (int j = 0; j < 4; j++) {
            for (size_t i = 0; i < nx; i++) y[i] = j ? x[i] + node[j] * h * k[j - 1][i] : x[i];
            EXPECT(fmi2SetTime(c, t + node[j] * h), 0);
            EXPECT(fmi2SetContinuousStates(c, y, nx), 0);
            EXPECT(fmi2GetDerivatives(c, k[j], nx), 0);
        }
        for (size_t i = 0; i < nx; i++)
            x[i] += h / 6.0 * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
        t += h;
        EXPECT(fmi2SetTime(c, t), 0);
        EXPECT(fmi2SetContinuousStates(c, x, nx), 0);
        EXPECT(fmi2CompletedIntegratorStep(c, 1, &enter, &terminate), 0);
        CHECK(!enter && !terminate, "completedIntegratorStep asked for an event or the end");
    }
    return 0;
}

/* Motor or Shaft in Model Exchange (nx continuous states): instantiate -> the parameters ->
 * initialize -> continuous-time mode -> the known answer of run_model, integrated here by
 * Runge-Kutta -> refusals (state vectors of the wrong length) -> the state round trip ->
 * terminate -> freeInstance. */
static int run_model_exchange(const char *guid, const char *model, size_t nx, int report) {
    fmi2Component c = fmi2Instantiate("partner-me", 0, guid, NULL, &fmi2_callbacks, 0, 0);
    CHECK(c != NULL, "%s: fmi2Instantiate(fmi2ModelExchange) returned NULL", model);
    EXPECT(fmi2_setup_and_enter(c), 0);
    int motor = strcmp(model, "Motor") == 0;
    if (motor ? motor_at_set_point(c) : shaft_released(c)) return 1;
    EXPECT(fmi2ExitInitializationMode(c), 0);
    fmi2EventInfo info;
    EXPECT(fmi2NewDiscreteStates(c, &info), 0);
    CHECK(!info.newDiscreteStatesNeeded && !info.nextEventTimeDefined, "%s: an event asked for", model);
    EXPECT(fmi2EnterContinuousTimeMode(c), 0);
    double nominal[NX_MAX];
    CHECK(nx <= NX_MAX, "%zu states: more than the driver holds", nx);
    EXPECT(fmi2GetNominalsOfContinuousStates(c, nominal, nx), 0);
    double t = 0.0, worst;
    if (motor) {
        /* At the set-point the torque holds; then 10 rad/s below it, the lagged PI answer. */
        if (runge_kutta(c, nx, t, 1e-4, 50)) return 1;
        t += 50 * 1e-4;
        CHECK(fabs(get1(c, M_T) - MOTOR_T0) < 1e-9, "Motor (Model Exchange): at the set-point T = %.17g", get1(c, M_T));
        EXPECT(set1(c, M_W, MOTOR_SET_POINT - MOTOR_E), 0);
        double h = 1e-5;
        worst = 0.0;
        for (int k = 1; k <= 20; k++) {
            if (runge_kutta(c, nx, t, h, 100)) return 1;
            t += 100 * h;
            worst = fmax(worst, fabs(get1(c, M_T) - motor_torque(k * 100 * h)));
        }
        if (report) printf("Motor (Model Exchange, Runge-Kutta h = 10 us): largest |T - lagged PI answer| = %.3g N.m over 20 ms\n", worst);
        CHECK(worst < 5e-5, "Motor (Model Exchange): T off the analytic answer by %g N.m", worst);
    } else {
        double want, half = shaft_half_period(c, &want);
        if (runge_kutta(c, nx, t, half / 2000.0, 2000)) return 1;
        t += half;
        double phi = get1(c, S_PHI);
        worst = fabs(phi - want);
        if (report) printf("Shaft (Model Exchange, Runge-Kutta 2000 steps): phi(pi/wd) = %.9g rad (analytic %.9g)\n", phi, want);
        CHECK(worst < 1e-7 * SHAFT_PHI0, "Shaft (Model Exchange): phi(pi/wd) = %.12g, analytic %.12g", phi, want);
    }
    double x[NX_MAX + 1] = {0.0};
    EXPECT(fmi2GetContinuousStates(c, x, nx + 1), 3);  /* the wrong length */
    EXPECT(fmi2SetContinuousStates(c, x, nx - 1), 3);
    EXPECT(fmi2GetDerivatives(c, x, nx + 1), 3);
    EXPECT(fmi2DoStep(c, t, 1e-3, 1), 3);              /* a Co-Simulation call */
    fmi2FMUstate saved = NULL;
    fmi2ValueReference probe = motor ? M_T : S_PHI;
    double before = get1(c, probe);
    EXPECT(fmi2GetFMUstate(c, &saved), 0);
    if (runge_kutta(c, nx, t, 1e-5, 3)) return 1;
    EXPECT(fmi2SetFMUstate(c, saved), 0);
    double after = get1(c, probe);
    CHECK(memcmp(&before, &after, sizeof before) == 0, "%s (Model Exchange): the restored state gave %.17g, not %.17g", model, after, before);
    EXPECT(fmi2FreeFMUstate(c, &saved), 0);
    EXPECT(fmi2EnterEventMode(c), 0);
    EXPECT(fmi2Terminate(c), 0);
    fmi2FreeInstance(c);
    return 0;
}

int main(int argc, char **argv) {
    if (argc != 5 && argc != 6) {
        fprintf(stderr, "usage: %s LIBRARY GUID Motor|Load|Shaft CYCLES [STATES]\n", argv[0]);
        return 2;
    }
    size_t nx = argc == 6 ? (size_t)atoi(argv[5]) : 0;
    library_t lib = fmi2_load(argv[1]);
    if (!lib) return 1;
    const char *model = argv[3];
    int cycles = atoi(argv[4]);
    for (cycle = 0; cycle < cycles; cycle++) {
        fmi2Component c = fmi2Instantiate("partner", 1, argv[2], NULL, &fmi2_callbacks, 0, 0);
        if (!c) { fprintf(stderr, "fmi2Instantiate returned NULL (cycle %d)\n", cycle); return 1; }
        CHECK(fmi2Instantiate("partner", 1, "{not-a-guid}", NULL, &fmi2_callbacks, 0, 0) == NULL,
              "an unknown GUID was instantiated");
        EXPECT(fmi2_setup_and_enter(c), 0);
        double t, h;
        fmi2ValueReference probe, fixed;
        int rc = run_model(c, model, &t, &h, &probe, &fixed, cycle == cycles - 1);
        if (rc) return rc;
        EXPECT(set1(c, fixed, 1.0), 3);                /* fixed after initialization */
        EXPECT(fmi2DoStep(c, t + 1.0, h, 1), 3);       /* not where the last step ended */
        fmi2FMUstate saved = NULL, copy = NULL;
        EXPECT(fmi2GetFMUstate(c, &saved), 0);
        size_t size = 0;
        char *bytes = NULL;
        EXPECT(fmi2_serialize(c, saved, &bytes, &size), 0);
        EXPECT(fmi2DeSerializeFMUstate(c, bytes, size, &copy), 0);
        EXPECT(fmi2DoStep(c, t, h, 1), 0);
        double first = get1(c, probe);
        EXPECT(fmi2SetFMUstate(c, copy), 0);
        EXPECT(fmi2DoStep(c, t, h, 1), 0);
        double again = get1(c, probe);
        CHECK(memcmp(&first, &again, sizeof first) == 0, "%s: the step repeated from the restored state gave %.17g, not %.17g", model, again, first);
        bytes[size / 2] ^= 1;                          /* corrupted: the checksum fails */
        fmi2FMUstate bad = NULL;
        EXPECT(fmi2DeSerializeFMUstate(c, bytes, size, &bad), 3);
        free(bytes);
        EXPECT(fmi2FreeFMUstate(c, &saved), 0);
        EXPECT(fmi2FreeFMUstate(c, &copy), 0);
        EXPECT(fmi2Reset(c), 0);
        EXPECT(fmi2_setup_and_enter(c), 0);
        EXPECT(fmi2ExitInitializationMode(c), 0);
        EXPECT(fmi2DoStep(c, 0.0, 1e-4, 1), 0);
        EXPECT(fmi2Terminate(c), 0);
        fmi2FreeInstance(c);
        if (strcmp(model, "Load") == 0) {
            rc = run_load_model_exchange(argv[2], cycle == cycles - 1);
            if (rc) return rc;
        } else if (nx > 0) {
            rc = run_model_exchange(argv[2], model, nx, cycle == cycles - 1);
            if (rc) return rc;
        }
    }
    printf("partner driver: %s, %d cycles, %lu log messages\n", model, cycles, messages);
    close_library(lib);
    return 0;
}
