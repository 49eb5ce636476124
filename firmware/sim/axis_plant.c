/*
 * The simulated prismatic axis (axis_plant.h): a first-order motor, the axis between
 * its stops, and the SRF05's noisy echo.
 */
#include "axis_plant.h"

#include <math.h>

#define TWO_PI 6.283185307179586

void axis_plant_defaults(struct axis_plant_config *config)
{
    config->start = 0.100;
    config->lower = 0.010;
    config->upper = 0.210;
    config->top_speed = AXIS_TOP_SPEED;
    config->time_constant = AXIS_TIME_CONSTANT;
    config->noise = AXIS_NOISE;
    config->seed = 13;
}

static double clamp(double x, double lo, double hi)
{
    return x < lo ? lo : (x > hi ? hi : x);
}

void axis_plant_init(struct axis_plant *plant, const struct axis_plant_config *config)
{
    plant->config = *config;
    plant->length = clamp(config->start, config->lower, config->upper);
    plant->speed = 0.0;
    plant->drive = 0;
    /* xorshift64* needs a state other than 0; the seed's bits are mixed in first
     * (a SplitMix64 step) so neighbouring seeds give unrelated noise */
    uint64_t z = config->seed + 0x9E3779B97F4A7C15ull;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    plant->rng = z ? z : 1;
    plant->has_spare = 0;
    plant->spare = 0.0;
}

void axis_plant_drive(struct axis_plant *plant, int16_t drive)
{
    if (drive > AXIS_FULL_DRIVE)
        drive = AXIS_FULL_DRIVE;
    if (drive < -AXIS_FULL_DRIVE)
        drive = -AXIS_FULL_DRIVE;
    plant->drive = drive;
}

void axis_plant_advance(struct axis_plant *plant, double dt)
{
    const struct axis_plant_config *c = &plant->config;
    if (!(dt > 0.0))
        return;
    double target = c->top_speed * plant->drive / AXIS_FULL_DRIVE;
    double tau = c->time_constant;
    /* v(t) = target + (v0 - target) e^(-t/tau), and its integral over the step */
    double decay = tau > 0.0 ? exp(-dt / tau) : 0.0;
    double gap = plant->speed - target;
    double length = plant->length + target * dt + gap * tau * (1.0 - decay);
    double speed = target + gap * decay;
    if (length <= c->lower) {
        length = c->lower;
        if (speed < 0.0)
            speed = 0.0;
    } else if (length >= c->upper) {
        length = c->upper;
        if (speed > 0.0)
            speed = 0.0;
    }
    plant->length = length;
    plant->speed = speed;
}

double axis_plant_length(const struct axis_plant *plant)
{
    return plant->length;
}

double axis_plant_speed(const struct axis_plant *plant)
{
    return plant->speed;
}

/* xorshift64* (Vigna): 64 random bits; the top 53 make a double in (0, 1] */
static double uniform(struct axis_plant *plant)
{
    uint64_t x = plant->rng;
    x ^= x >> 12;
    x ^= x << 25;
    x ^= x >> 27;
    plant->rng = x;
    uint64_t bits = (x * 0x2545F4914F6CDD1Dull) >> 11;
    return (double)(bits + 1) / 9007199254740992.0;
}

/* a standard normal deviate: Box-Muller, the pair's second value kept for the next call */
static double normal(struct axis_plant *plant)
{
    if (plant->has_spare) {
        plant->has_spare = 0;
        return plant->spare;
    }
    double r = sqrt(-2.0 * log(uniform(plant)));
    double a = TWO_PI * uniform(plant);
    plant->spare = r * sin(a);
    plant->has_spare = 1;
    return r * cos(a);
}

double axis_plant_echo(struct axis_plant *plant)
{
    double measured = plant->length + plant->config.noise * normal(plant);
    if (measured < 0.0)
        measured = 0.0;
    return 2.0 * measured / AXIS_SOUND_SPEED;
}
