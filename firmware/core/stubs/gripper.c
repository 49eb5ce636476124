/* Placeholder for a build without core/gripper.c (the Makefile uses it only then). */
#include "gripper.h"

void gripper_update(void) {}
