/* Placeholder for a build without core/legacy.c (the Makefile uses it only then). */
#include "legacy.h"

void legacy_init(void) {}
void legacy_step(uint32_t now_us) { (void)now_us; }
