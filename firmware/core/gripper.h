/*
 * The gripper: a hobby servo on 50 Hz pulses, width = pulse_min + (pulse_max -
 * pulse_min) * goal / 180 while torque is on, no pulses while it is off; register 44
 * reads the width. gripper.c implements it.
 */
#ifndef ARMLAB_GRIPPER_H
#define ARMLAB_GRIPPER_H

/* After power-up (and RESET) and after every committed write: the pulse from the table. */
void gripper_update(void);

#endif
