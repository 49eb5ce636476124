/* The runner's bookkeeping (check.h). */
#include "check.h"

#include <stdio.h>

static unsigned failures_in_test;
unsigned check_passed, check_failed;

void check_run(const char *name, void (*test)(void))
{
    failures_in_test = 0;
    test();
    if (failures_in_test) {
        check_failed++;
        printf("FAIL %s\n", name);
    } else {
        check_passed++;
    }
}

bool check_that(bool ok, const char *what, const char *file, int line)
{
    if (!ok) {
        failures_in_test++;
        printf("  %s:%d: %s\n", file, line, what);
    }
    return ok;
}

bool check_bytes(const uint8_t *got, uint16_t got_n, const uint8_t *want, uint16_t want_n,
                 const char *what, const char *file, int line)
{
    uint16_t i;
    bool same = got_n == want_n;
    for (i = 0; same && i < got_n; i++) {
        same = got[i] == want[i];
    }
    if (!same) {
        failures_in_test++;
        printf("  %s:%d: %s:\n    got ", file, line, what);
        for (i = 0; i < got_n; i++) {
            printf(" %02X", got[i]);
        }
        printf("\n    want");
        for (i = 0; i < want_n; i++) {
            printf(" %02X", want[i]);
        }
        printf("\n");
    }
    return same;
}
