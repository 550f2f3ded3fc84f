/* What the two platform drivers, driver.c (FMI 2.0) and driver3.c (FMI 3.0), share: the
 * form of the lines test_win64.py compares between linux64 and win64 (doubles as the hex of
 * their bits, so the lines are equal exactly when the values are to the last bit), and the
 * end of a run with the last line the test checks.
 *
 * Included by exactly one source file of each driver: everything is static.
 */
#ifndef PLATFORM_CHECK_H
#define PLATFORM_CHECK_H

#include <inttypes.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "../c/library.h"

/* The bits of x. */
static inline uint64_t bits(double x) {
    uint64_t u;
    memcpy(&u, &x, sizeof u);
    return u;
}

/* Prints "TAG K HEX..." for the n values x, each as the hex of its bits, without the end of
 * the line. */
static inline void print_bits(const char *tag, long k, const double *x, size_t n) {
    printf("%s %ld", tag, k);
    for (size_t i = 0; i < n; i++) printf(" %016" PRIx64, bits(x[i]));
}

/* The end of a run: unloads lib and prints the last line, "done: N failure(s)" followed by
 * `more`; the exit status, 0 when no check failed, else 1. */
static inline int finish(library_t lib, int failures, const char *more) {
    close_library(lib);
    printf("done: %d failure(s)%s\n", failures, more);
    fflush(stdout);
    return failures ? 1 : 0;
}

#endif
