/* Runs every suite (the list build/test/suites.h is made from tests/test_*.c). */
#include <stdio.h>

#include "check.h"

extern unsigned check_passed, check_failed;

#define SUITE(name) void name(void);
#include "suites.h"
#undef SUITE

int main(void)
{
#define SUITE(name) name();
#include "suites.h"
#undef SUITE
    printf("%u passed, %u failed\n", check_passed, check_failed);
    return check_failed ? 1 : 0;
}
