/*
 * The gripper's pulse: width = pulse_min + (pulse_max - pulse_min) x goal / 180, half up,
 * while torque is on; no pulses while it is off; register 44 reads the width.
 */
#include "axis_test_util.h"
#include "check.h"

/* The width the board gives the HAL and register 44 both, for a goal angle. */
static long width_at(uint8_t degrees)
{
    long reg;
    CHECK_EQ(axis_write(REG_GRIPPER_GOAL, degrees, 1), 0);
    reg = axis_read(REG_GRIPPER_PRESENT_PULSE, 2);
    CHECK_EQ(reg, mock_gripper_us());
    return reg;
}

static void no_pulses_while_torque_is_off(void)
{
    util_boot(1);
    CHECK_EQ(mock_gripper_us(), 0);
    CHECK_EQ(axis_read(REG_GRIPPER_PRESENT_PULSE, 2), 0);
    CHECK_EQ(width_at(45), 0);
    CHECK_EQ(axis_write(REG_TORQUE_ENABLE, 1, 1), 0);
    CHECK_EQ(mock_gripper_us(), 1050);          /* 600 + 1800 x 45 / 180 */
    CHECK_EQ(axis_write(REG_TORQUE_ENABLE, 0, 1), 0);
    CHECK_EQ(mock_gripper_us(), 0);
    CHECK_EQ(axis_read(REG_GRIPPER_PRESENT_PULSE, 2), 0);
}

static void factory_calibration(void)
{
    util_boot(1);
    CHECK_EQ(axis_write(REG_TORQUE_ENABLE, 1, 1), 0);
    CHECK_EQ(axis_read(REG_GRIPPER_PRESENT_PULSE, 2), 1500);   /* 90 degrees at power-up */
    CHECK_EQ(width_at(0), 600);
    CHECK_EQ(width_at(180), 2400);
    CHECK_EQ(width_at(1), 610);                 /* 610.0 */
    CHECK_EQ(width_at(7), 670);                 /* 670.0 */
}

static void calibration_registers_and_rounding(void)
{
    util_boot(0);                               /* the gripper needs no axis */
    CHECK_EQ(axis_write(REG_TORQUE_ENABLE, 1, 1), 0);
    CHECK_EQ(axis_write(REG_GRIPPER_PULSE_MIN, 1000, 2), 0);
    CHECK_EQ(axis_write(REG_GRIPPER_PULSE_MAX, 2000, 2), 0);
    CHECK_EQ(width_at(45), 1250);
    CHECK_EQ(width_at(1), 1006);                /* 1005.56 */
    CHECK_EQ(axis_write(REG_GRIPPER_PULSE_MAX, 1001, 2), 0);
    CHECK_EQ(width_at(90), 1001);               /* 1000.5: half up */
    CHECK_EQ(width_at(89), 1000);               /* 1000.49 */
    CHECK_EQ(axis_write(REG_GRIPPER_PULSE_MIN, 2000, 2), 0);   /* reversed: 2000 at 0 */
    CHECK_EQ(width_at(1), 1994);                /* 1994.45 */
    CHECK_EQ(axis_write(REG_GRIPPER_PULSE_MIN, 1002, 2), 0);
    CHECK_EQ(width_at(90), 1002);               /* 1001.5: half up */
}

static void reset_restores_the_factory_pulse(void)
{
    uint8_t out[UTIL_CAP];
    util_boot(1);
    CHECK_EQ(axis_write(REG_GRIPPER_PULSE_MIN, 1000, 2), 0);
    CHECK_EQ(axis_write(REG_TORQUE_ENABLE, 1, 1), 0);
    CHECK_EQ(mock_gripper_us(), 1700);          /* 1000 + 1400 x 90 / 180 */
    util_instruction(AXIS_TEST_ID, INST_RESET, 0, 0);
    (void)util_pc(out);
    CHECK_EQ(mock_gripper_us(), 0);             /* torque off again */
    CHECK_EQ(axis_write(REG_TORQUE_ENABLE, 1, 1), 0);
    CHECK_EQ(mock_gripper_us(), 1500);          /* 600 + 1800 x 90 / 180 */
    CHECK_EQ(width_at(10), 700);
}

void suite_test_gripper(void)
{
    RUN(no_pulses_while_torque_is_off);
    RUN(factory_calibration);
    RUN(calibration_registers_and_rounding);
    RUN(reset_restores_the_factory_pulse);
}
