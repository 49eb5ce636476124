/*
 * The unit tests' runner: each tests/test_NAME.c defines void suite_test_NAME(void),
 * which runs its tests with RUN(fn); a test passes when none of its CHECKs fails. The
 * runner prints "N passed, N failed" and exits nonzero on any failure.
 */
#ifndef ARMLAB_CHECK_H
#define ARMLAB_CHECK_H

#include <stdbool.h>
#include <stdint.h>

void check_run(const char *name, void (*test)(void));
bool check_that(bool ok, const char *what, const char *file, int line);
bool check_bytes(const uint8_t *got, uint16_t got_n, const uint8_t *want, uint16_t want_n,
                 const char *what, const char *file, int line);

#define RUN(fn) check_run(#fn, fn)
#define CHECK(cond) check_that((cond), #cond, __FILE__, __LINE__)
#define CHECK_EQ(a, b) check_that((long)(a) == (long)(b), #a " == " #b, __FILE__, __LINE__)
#define CHECK_BYTES(got, n, want) \
    check_bytes((got), (n), (want), (uint16_t)sizeof(want), #got, __FILE__, __LINE__)

#endif
