/*
 * Legacy mode: the founding document's byte protocol ('P'..'U' read a servo's present
 * position, 0x01..0x06 write goal and speed, 0x07 the gripper in degrees, 0x08 one
 * SYNC_WRITE of six servos), PC at 115200 baud, bus at 1 000 000. legacy.c implements
 * it with hal.h's links and bridge_send().
 */
#ifndef ARMLAB_LEGACY_H
#define ARMLAB_LEGACY_H

#include <stdint.h>

void legacy_init(void);             /* after board_init has opened the links */
void legacy_step(uint32_t now_us);  /* every pass of the main loop in legacy mode */

#endif
