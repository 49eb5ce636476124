/*
 * The simulated prismatic axis: the SCARA's micromotor on its L293D, the axis it moves
 * and the SRF05 that measures it. Shared by the host build (hal/posix) and the simavr
 * harness, so both boards in the loop see the same machine.
 *
 * - Motor: drive -255..255 (the sign lengthens or shortens the axis, the magnitude is
 *   the PWM duty) gives a target speed drive / 255 x 50 mm/s; the speed follows it as a
 *   first-order lag (time constant 30 ms), integrated exactly over each step, so a
 *   coarse step and a fine one reach the same length.
 * - Travel: the length stays within the mechanical stops (default 10..210 mm, just
 *   outside the 20..200 mm the board's limit registers allow); at a stop the speed into
 *   it is zero.
 * - SRF05: one measurement is the length plus Gaussian noise (sigma 0.3 mm, from a
 *   seeded generator: the same seed, the same noise), and its echo lasts the sound's
 *   round trip, 2 x length / 343 m/s.
 *
 * A pure module: no I/O, no clock of its own. The caller steps it by its own time (the
 * monotonic clock on the host, simulated cycles under simavr).
 */
#ifndef ARMLAB_AXIS_PLANT_H
#define ARMLAB_AXIS_PLANT_H

#include <stdint.h>

#define AXIS_TOP_SPEED      0.050   /* m/s at full drive */
#define AXIS_TIME_CONSTANT  0.030   /* s, the motor's speed lag */
#define AXIS_NOISE          0.3e-3  /* m, one measurement's standard deviation */
#define AXIS_SOUND_SPEED    343.0   /* m/s */
#define AXIS_FULL_DRIVE     255

struct axis_plant_config {
    double start;          /* m, the length at power-up */
    double lower, upper;   /* m, the mechanical stops */
    double top_speed;      /* m/s at full drive */
    double time_constant;  /* s */
    double noise;          /* m, standard deviation of a measurement (0: exact) */
    uint64_t seed;         /* the noise generator's seed */
};

struct axis_plant {
    struct axis_plant_config config;
    double length;         /* m */
    double speed;          /* m/s, + lengthening */
    int16_t drive;         /* the drive in force, -255..255 */
    uint64_t rng;          /* xorshift64* state, never 0 */
    double spare;          /* the second normal deviate of the last Box-Muller pair */
    int has_spare;
};

/* The defaults: start 100 mm, stops 10..210 mm, 50 mm/s, 30 ms, 0.3 mm, seed 13. */
void axis_plant_defaults(struct axis_plant_config *config);
/* At rest at config->start (clamped to the stops), drive 0. */
void axis_plant_init(struct axis_plant *plant, const struct axis_plant_config *config);
/* The drive from now on; values outside -255..255 are taken as full drive. */
void axis_plant_drive(struct axis_plant *plant, int16_t drive);
/* Move time on by dt seconds (dt <= 0: nothing happens). */
void axis_plant_advance(struct axis_plant *plant, double dt);
double axis_plant_length(const struct axis_plant *plant);   /* m, the true length */
double axis_plant_speed(const struct axis_plant *plant);    /* m/s */
/* One SRF05 measurement now: the echo's width in seconds (the noisy length's round trip,
 * never negative). Each call draws new noise. */
double axis_plant_echo(struct axis_plant *plant);

#endif
