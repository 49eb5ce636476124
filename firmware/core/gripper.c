/*
 * The gripper: a hobby servo on 50 Hz pulses. The goal angle (degrees 0..180) maps
 * linearly onto the calibration registers, pulse_min at 0 and pulse_max at 180:
 *
 *   width = (pulse_min * (180 - goal) + pulse_max * goal + 90) / 180   (half up)
 *
 * which is pulse_min + (pulse_max - pulse_min) * goal / 180 rounded half up, with every
 * term non-negative for goals 0..180 (the register's range). The pulses run while the
 * torque is on; with it off there are none (width 0). Register 44 reads the width.
 */
#include "gripper.h"

#include "hal.h"
#include "table.h"

#define SPAN 180                    /* degrees of the goal's scale */

/* The pulse for `degrees` between lo (0 degrees) and hi (180 degrees), half up; a goal
 * past 180 (legacy mode does not check its byte) extends the line. 0 if it would not be
 * a positive width. */
static uint16_t width_for(int32_t lo, int32_t hi, int32_t degrees)
{
    int32_t twice = 2 * (lo * SPAN + (hi - lo) * degrees) + SPAN;
    int32_t w;
    if (twice <= 0)
        return 0;
    w = twice / (2 * SPAN);
    return (uint16_t)(w > 0xFFFF ? 0xFFFF : w);
}

void gripper_update(void)
{
    uint16_t width = 0;
    if (table_mem[REG_TORQUE_ENABLE])
        width = width_for(table_get16(REG_GRIPPER_PULSE_MIN), table_get16(REG_GRIPPER_PULSE_MAX),
                          table_mem[REG_GRIPPER_GOAL]);
    table_put16(REG_GRIPPER_PRESENT_PULSE, width);
    hal_gripper_pulse(width);       /* after writes only, not every pass: cheap */
}
