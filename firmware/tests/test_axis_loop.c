/*
 * The axis' loop closed on the mock machine: a tiny model of the axis in the test turns
 * the motor drive into speed and length, and the length into the SRF05's echo width.
 *
 * Model: the micromotor is first order, tau dv/dt = (drive / 255) v0 - v - load v0, with
 * the 50 mm/s top speed v0, a 20 ms time constant and a constant load as a fraction of
 * the motor's pull (the SCARA's moving parts weigh about 42 % of its 10 N stall force);
 * the sensor reads the length plus Gaussian noise of 0.3 mm (seeded), the echo being
 * 2 length / 343 m/s to the microsecond. The loop must settle a 100 mm step within
 * +-1 mm; the settling time is printed for the README's figure.
 */
#include <stdio.h>

#include "axis_test_util.h"
#include "check.h"

#define V0 0.050                    /* m/s */
#define TAU 0.020                   /* s */
#define NOISE 0.3e-3                /* m */
#define SOUND 343.0                 /* m/s */
#define TOLERANCE 1.0e-3            /* m */

struct plant {
    double length;                  /* m */
    double speed;                   /* m/s */
    double load;                    /* of the motor's pull, + pulls the axis shorter */
    uint64_t seed;                  /* xorshift64 state */
};

static double uniform(struct plant *p)
{
    p->seed ^= p->seed << 13;
    p->seed ^= p->seed >> 7;
    p->seed ^= p->seed << 17;
    return (double)(p->seed >> 11) / 9007199254740992.0;
}

/* A standard normal deviate: the sum of 12 uniforms less 6 (close enough for noise). */
static double normal(struct plant *p)
{
    double s = 0.0;
    int k;
    for (k = 0; k < 12; k++)
        s += uniform(p);
    return s - 6.0;
}

/* The echo the sensor would give now, to the microsecond (half up). */
static int32_t echo_us(struct plant *p)
{
    double measured = p->length + NOISE * normal(p);
    return (int32_t)(2.0 * measured / SOUND * 1e6 + 0.5);
}

/* One 100 us pass of the main loop, the plant integrated over it in 10 us steps. */
static void pass(struct plant *p)
{
    double duty, h = AXIS_TEST_PASS_US * 1e-7;
    int k;
    mock_set_echo_us(echo_us(p));
    board_step();
    duty = mock_motor() / 255.0;
    for (k = 0; k < 10; k++) {
        p->speed += h * ((duty - p->load) * V0 - p->speed) / TAU;
        p->length += h * p->speed;
    }
    mock_advance_us(AXIS_TEST_PASS_US);
}

static double absolute(double x) { return x < 0 ? -x : x; }

/* Step from start to goal (m) with torque on; the time (s) after which the length stays
 * within the tolerance, run for `seconds`; *worst: the largest error in the last second. */
static double step(struct plant *p, double start, double goal, double seconds, double *worst)
{
    uint32_t k, passes = (uint32_t)(seconds * 1e6 / AXIS_TEST_PASS_US);
    double settled = 0.0, t;
    p->length = start;
    p->speed = 0.0;
    util_boot(1);
    mock_set_echo_us(echo_us(p));
    axis_run_us(40000u);            /* the first readings: the goal is where the axis is */
    CHECK_EQ(axis_write(REG_TORQUE_ENABLE, 1, 1), 0);
    CHECK_EQ(axis_write(REG_PRISMATIC_GOAL, (uint16_t)(goal * 1e4 + 0.5), 2), 0);
    *worst = 0.0;
    for (k = 1; k <= passes; k++) {
        pass(p);
        t = k * AXIS_TEST_PASS_US * 1e-6;
        if (absolute(p->length - goal) > TOLERANCE)
            settled = t;
        if (t > seconds - 1.0 && absolute(p->length - goal) > *worst)
            *worst = absolute(p->length - goal);
    }
    return settled;
}

static void settles_a_100_mm_step(void)
{
    struct plant p = { 0.0, 0.0, 0.0, 0x13a5u };
    double worst, up, down;
    up = step(&p, 0.050, 0.150, 5.0, &worst);
    CHECK(worst < TOLERANCE);
    CHECK(up > 1.9 && up < 2.5);    /* 100 mm at 50 mm/s is 2 s of ramp */
    CHECK_EQ(axis_read(REG_MOVING, 1), 0);
    printf("  axis 100 mm step (no load): settled within 1 mm after %.3f s, "
           "worst error in the last second %.2f mm\n", up, worst * 1e3);
    p.load = 0.42;
    up = step(&p, 0.050, 0.150, 6.0, &worst);
    CHECK(worst < TOLERANCE);
    down = step(&p, 0.150, 0.050, 5.0, &worst);
    CHECK(worst < TOLERANCE);
    printf("  axis 100 mm step (42 %% load): up %.3f s, down %.3f s, worst error %.2f mm\n",
           up, down, worst * 1e3);
}

/* The moving speed is the reference's: 10 mm/s moves 10 mm in a second, moving = 1 on
 * the way; a retracting axis reports its speed with bit 10. */
static void ramps_at_the_moving_speed(void)
{
    struct plant p = { 0.100, 0.0, 0.0, 0x5eedu };
    uint32_t k;
    long speed;
    util_boot(1);
    mock_set_echo_us(echo_us(&p));
    axis_run_us(40000u);
    CHECK_EQ(axis_write(REG_TORQUE_ENABLE, 1, 1), 0);
    CHECK_EQ(axis_write(REG_PRISMATIC_SPEED, 100, 2), 0);
    CHECK_EQ(axis_write(REG_PRISMATIC_GOAL, 500, 2), 0);            /* 50 mm: shorter */
    for (k = 0; k < 10000u; k++)    /* 1 s */
        pass(&p);
    CHECK(absolute(p.length - 0.090) < 1.5e-3);
    CHECK_EQ(axis_read(REG_MOVING, 1), 1);
    speed = axis_read(REG_PRISMATIC_PRESENT_SPEED, 2);
    CHECK(speed & 0x400);                       /* retracting */
    CHECK((speed & 0x3FF) >= 70 && (speed & 0x3FF) <= 130);   /* 10 +- 3 mm/s */
}

void suite_test_axis_loop(void)
{
    RUN(settles_a_100_mm_step);
    RUN(ramps_at_the_moving_speed);
}
