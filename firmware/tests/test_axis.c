/*
 * The prismatic axis on the mock machine: the sensor's schedule, its registers, the
 * limits, the board without an axis, torque off, the PI law's gains and anti-windup.
 * Expected values are worked by hand from the facts: length = echo x 343 m/s / 2, kp =
 * 500 duty/m and ki = 2500 duty/(m s) on the -255..255 drive, one reading per 20 ms.
 */
#include "axis_test_util.h"
#include "check.h"

/* One 20 ms period with the clock moving in 100 us steps. */
static void period(void) { axis_run_us(20000u); }

static void triggers_every_20_ms(void)
{
    util_boot(1);
    axis_run_us(1000000u);                      /* triggers at 0, 20, ..., 980 ms */
    CHECK_EQ(mock_triggers(), 50);
}

static void length_and_echo_registers(void)
{
    util_boot(1);
    mock_set_echo_us(1234);                     /* 1234 us x 0.1715 mm/us = 211.631 mm */
    period();
    CHECK_EQ(axis_read(REG_PRISMATIC_PRESENT, 2), 2116);
    CHECK_EQ(axis_read(REG_ECHO_TIME, 2), 1234);
    mock_set_echo_us(100);                      /* 17.15 mm: half up to 172 */
    period();
    CHECK_EQ(axis_read(REG_PRISMATIC_PRESENT, 2), 172);
    mock_set_echo_us(583);                      /* 99.9845 mm */
    period();
    CHECK_EQ(axis_read(REG_PRISMATIC_PRESENT, 2), 1000);
}

static void power_up_goal_is_the_present_length(void)
{
    util_boot(1);                               /* the mock's echo: 1000 us, 171.5 mm */
    period();
    CHECK_EQ(axis_read(REG_PRISMATIC_GOAL, 2), 1715);
    CHECK_EQ(axis_read(REG_MOVING, 1), 0);
    CHECK_EQ(mock_motor(), 0);                  /* torque is off at power-up */
}

static void goal_outside_the_limits_is_refused(void)
{
    util_boot(1);
    period();
    CHECK_EQ(axis_write(REG_PRISMATIC_GOAL, 2000, 2), 0);
    CHECK_EQ(axis_write(REG_PRISMATIC_UPPER_LIMIT, 1500, 2), 0);    /* EEPROM */
    CHECK_EQ(axis_write(REG_PRISMATIC_GOAL, 1501, 2), ERR_ANGLE_LIMIT);
    CHECK_EQ(axis_read(REG_PRISMATIC_GOAL, 2), 2000);               /* not taken */
    CHECK_EQ(axis_write(REG_PRISMATIC_LOWER_LIMIT, 500, 2), 0);
    CHECK_EQ(axis_write(REG_PRISMATIC_GOAL, 499, 2), ERR_ANGLE_LIMIT);
    CHECK_EQ(axis_write(REG_PRISMATIC_GOAL, 500, 2), 0);
    CHECK_EQ(axis_write(REG_PRISMATIC_SPEED, 100, 2), 0);           /* speed alone: no limit */
}

/* Limits written once are the board's limits after a power cycle (EEPROM in NV). */
static void limits_kept_over_a_power_cycle(void)
{
    util_boot(1);
    period();
    CHECK_EQ(axis_write(REG_PRISMATIC_UPPER_LIMIT, 1000, 2), 0);
    axis_power_cycle(1);
    period();
    CHECK_EQ(axis_read(REG_PRISMATIC_UPPER_LIMIT, 2), 1000);
    CHECK_EQ(axis_write(REG_PRISMATIC_GOAL, 1001, 2), ERR_ANGLE_LIMIT);
    CHECK_EQ(axis_write(REG_PRISMATIC_GOAL, 1000, 2), 0);
}

static void board_without_the_axis(void)
{
    util_boot(0);
    CHECK_EQ(axis_write(REG_TORQUE_ENABLE, 1, 1), 0);
    CHECK_EQ(axis_write(REG_PRISMATIC_GOAL, 1000, 2), ERR_RANGE);
    CHECK_EQ(axis_write(REG_PRISMATIC_SPEED, 0, 2), ERR_RANGE);
    axis_run_us(100000u);
    CHECK_EQ(mock_triggers(), 0);
    CHECK_EQ(mock_motor(), 0);
    CHECK_EQ(axis_read(REG_PRISMATIC_PRESENT, 2), 0);
    CHECK_EQ(axis_read(REG_PRISMATIC_PRESENT_SPEED, 2), 0);
    CHECK_EQ(axis_read(REG_ECHO_TIME, 2), 0);
    CHECK_EQ(axis_read(REG_MOVING, 1), 0);
    CHECK_EQ(axis_read(REG_PRISMATIC_GOAL, 2), 0);
}

/* The goal 1 mm beyond the reading: the first reading's drive is kp e + ki T e with
 * e = the reading's error, then the integral adds ki T e per reading. */
static void pi_gains(void)
{
    int16_t first;
    util_boot(1);
    period();                                   /* goal = 1715 = 171.5 mm */
    CHECK_EQ(axis_write(REG_TORQUE_ENABLE, 1, 1), 0);
    period();
    CHECK_EQ(mock_motor(), 0);                  /* at the goal: no error, no drive */
    /* 994 us: (994 x 343 + 1) / 2 = 170 471 um, e = 171 500 - 170 471 = 1029 um;
     * kp e = 0.1275 x 1029 = 131.2, ki T e = 0.6375 x 0.02 x 1029 = 13.1 */
    mock_set_echo_us(994);
    period();
    first = mock_motor();
    CHECK(first >= 143 && first <= 145);
    period();
    CHECK(mock_motor() - first >= 12 && mock_motor() - first <= 14);
    mock_set_echo_us(1006);                     /* the same error the other way */
    axis_run_us(200000u);
    CHECK(mock_motor() < 0);
}

/* A stalled axis (the echo never changes) far from its goal saturates the drive; once
 * it is at the goal the drive falls back at once: the integral did not wind up. */
static void anti_windup(void)
{
    util_boot(1);
    period();
    CHECK_EQ(axis_write(REG_TORQUE_ENABLE, 1, 1), 0);
    CHECK_EQ(axis_write(REG_PRISMATIC_GOAL, 1815, 2), 0);           /* 10 mm further */
    axis_run_us(3000000u);
    CHECK_EQ(mock_motor(), 255);
    mock_set_echo_us(1058);                     /* 181.447 mm: 0.053 mm short */
    period();
    CHECK(mock_motor() >= 0 && mock_motor() < 64);  /* wound up: 255 */
}

static void torque_off_stops_the_motor(void)
{
    util_boot(1);
    period();
    CHECK_EQ(axis_write(REG_TORQUE_ENABLE, 1, 1), 0);
    CHECK_EQ(axis_write(REG_PRISMATIC_GOAL, 500, 2), 0);
    axis_run_us(100000u);
    CHECK_EQ(mock_motor(), -255);
    CHECK_EQ(axis_read(REG_MOVING, 1), 1);
    CHECK_EQ(axis_write(REG_TORQUE_ENABLE, 0, 1), 0);
    CHECK_EQ(mock_motor(), 0);                  /* at once, not at the next reading */
    axis_run_us(100000u);
    CHECK_EQ(mock_motor(), 0);
    CHECK_EQ(axis_read(REG_MOVING, 1), 0);
}

/* No echo at all: the motor stops, the sensor is tried again (every 40 ms). */
static void lost_echo_stops_the_motor(void)
{
    uint32_t before;
    util_boot(1);
    period();
    CHECK_EQ(axis_write(REG_TORQUE_ENABLE, 1, 1), 0);
    CHECK_EQ(axis_write(REG_PRISMATIC_GOAL, 500, 2), 0);
    period();
    CHECK(mock_motor() != 0);
    mock_set_echo_us(-1);
    before = mock_triggers();
    axis_run_us(400000u);
    CHECK_EQ(mock_motor(), 0);
    CHECK(mock_triggers() - before >= 9 && mock_triggers() - before <= 11);
}

void suite_test_axis(void)
{
    RUN(triggers_every_20_ms);
    RUN(length_and_echo_registers);
    RUN(power_up_goal_is_the_present_length);
    RUN(goal_outside_the_limits_is_refused);
    RUN(limits_kept_over_a_power_cycle);
    RUN(board_without_the_axis);
    RUN(pi_gains);
    RUN(anti_windup);
    RUN(torque_off_stops_the_motor);
    RUN(lost_echo_stops_the_motor);
}
