/*
 * The prismatic axis (the SCARA's board): the SRF05 measured every 20 ms, a PI loop on
 * the L293D to the goal length at the moving speed, the axis registers 30..46.
 * The core (device.c, board.c) calls these hooks; axis.c implements them.
 */
#ifndef ARMLAB_AXIS_H
#define ARMLAB_AXIS_H

#include <stdint.h>

/* Power-up, and after RESET has put the table back to its factory values: the goal
 * register = the present length, the controller at rest. has_axis 0: a board without
 * the axis (its registers read 0, the motor stays off). */
void axis_init(uint8_t has_axis, uint32_t now_us);

/* Extra error bits of a write of trial[start:end) (trial = the whole table as it would
 * be after the write): ANGLE_LIMIT for a goal outside the limit registers, RANGE for a
 * goal or speed write on a board without the axis; 0 otherwise. */
uint8_t axis_check(const uint8_t *trial, uint8_t start, uint8_t end);

/* A write of [start, end) has been committed (torque, goal, speed may have changed). */
void axis_written(uint8_t start, uint8_t end, uint32_t now_us);

/* Every pass of the main loop: the sensor's schedule, the control loop, the motor. */
void axis_step(uint32_t now_us);

/* Before a READ of [start, end): bring the dynamic registers up to date (present speed,
 * moving, ...). */
void axis_refresh(uint8_t start, uint8_t end, uint32_t now_us);

#endif
