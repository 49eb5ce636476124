/*
 * The SCARA's prismatic axis: a micromotor on an L293D, its length measured by an SRF05.
 *
 * Every 20 ms the sensor is triggered; when its echo has come back the echo width gives
 * the length (sound at 343 m/s, there and back), and that reading closes the loop:
 *
 *   reference: ramps toward the goal at the moving speed (0 or more than 50 mm/s: 50 mm/s,
 *              the motor's top speed), from where the axis was when the torque came on;
 *   drive:     an integer PI law on (reference - reading), -255..255, held until the next
 *              reading; the integral stops growing while the drive saturates in the
 *              error's direction (anti-windup);
 *   speed:     an alpha-beta tracker on the readings (the sensor is the only feedback;
 *              differentiating one 0.3 mm-noise reading from the next would give
 *              +-20 mm/s of noise, the tracker about +-0.7 mm/s).
 *
 * Internally lengths are micrometres, speeds micrometres per second (int32). The gains
 * are those of the axis' model in the simulator: kp = 500 duty per metre (full drive at
 * 2 mm of error; with the 50 mm/s motor the sampled loop's gain kp * v0 * 20 ms is 0.5,
 * well damped), ki = 2500 duty per metre-second (a 0.2 s integral time).
 */
#include "axis.h"

#include "hal.h"
#include "table.h"

#define PERIOD_US        20000UL   /* the SRF05 needs >= 20 ms between measurements */
#define ECHO_TIMEOUT_US  40000UL   /* it gives up after about 30 ms: no echo by then is lost */
#define ECHO_MIN_US      100       /* its echo pulse spans 100..25000 us */
#define ECHO_MAX_US      25000
#define MAX_SPEED        500       /* 0.1 mm/s: the micromotor's 50 mm/s */
#define ARRIVED_UM       1000      /* within +-1 mm the axis has arrived */
#define DIRECTION_BIT    0x400u    /* present speed's bit 10: retracting */
#define DRIVE_MAX        255
#define Q                65536     /* the PI law's fixed point (Q16 duty) */
#define KP_Q16           8356      /* 0.1275 duty/um (255 at 2 mm) */
#define KI_Q16           836       /* 0.6375 duty/(um s) x 20 ms: per reading */
#define ERROR_CLAMP_UM   100000    /* beyond 100 mm the drive is saturated anyway */
#define INTEGRAL_CLAMP   ((int32_t)DRIVE_MAX * Q)
#define SPEED_CLAMP_UMS  200000    /* 4 x the motor's top speed */

static struct {
    uint8_t has_axis;
    uint8_t waiting;        /* triggered, the echo not back yet */
    uint8_t seen;           /* a reading has come in since axis_init */
    uint8_t goal_known;     /* the goal register holds a length (power-up: the first reading) */
    uint8_t driving;        /* the torque was on at the last reading */
    uint32_t trigger_at;    /* us of the last trigger */
    uint32_t sample_at;     /* us of the last reading */
    int32_t reference;      /* um */
    int32_t integral;       /* Q16 duty */
    int32_t position;       /* um, the tracker's */
    int32_t speed;          /* um/s, the tracker's */
    int16_t drive;          /* the last hal_motor drive */
    uint16_t speed_reg;     /* the present speed register of speed: kept with it, so a
                               READ does no 32-bit division (~600 cycles on the AVR) */
    uint16_t length;        /* 0.1 mm, the last reading */
    uint16_t echo;          /* us, the last echo */
} ax;

static uint32_t since(uint32_t now, uint32_t then) { return now - then; }   /* wrap-safe */

static uint16_t le16(const uint8_t *p) { return (uint16_t)(p[0] | (uint16_t)p[1] << 8); }

static int32_t clamp32(int32_t v, int32_t lo, int32_t hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

static void drive(int16_t value)
{
    if (value != ax.drive) {
        ax.drive = value;
        hal_motor(value);
    }
}

static uint8_t torque_on(void) { return table_mem[REG_TORQUE_ENABLE] != 0; }

/* The goal, kept inside the limit registers (they may have been narrowed since). */
static int32_t target_um(void)
{
    int32_t goal = table_get16(REG_PRISMATIC_GOAL);
    int32_t lower = table_get16(REG_PRISMATIC_LOWER_LIMIT);
    int32_t upper = table_get16(REG_PRISMATIC_UPPER_LIMIT);
    if (lower <= upper)
        goal = clamp32(goal, lower, upper);
    return goal * 100;
}

/* um the reference may move in dt_us at the moving speed (0.1 mm/s = 100 um/s). */
static int32_t ramp_step(uint32_t dt_us)
{
    int32_t speed = table_get16(REG_PRISMATIC_SPEED);
    if (speed == 0 || speed > MAX_SPEED)
        speed = MAX_SPEED;
    if (dt_us > 5 * PERIOD_US)
        dt_us = 5 * PERIOD_US;
    return (int32_t)(((uint32_t)speed * dt_us + 5000u) / 10000u);
}

static void ramp(uint32_t dt_us)
{
    int32_t target = target_um(), step = ramp_step(dt_us);
    int32_t gap = target - ax.reference;
    ax.reference += clamp32(gap, -step, step);
}

/* The PI law on the error (um); the integral is frozen while the drive saturates in the
 * error's direction. */
static int16_t pi_drive(int32_t error)
{
    int32_t p, i, u;
    error = clamp32(error, -ERROR_CLAMP_UM, ERROR_CLAMP_UM);
    p = KP_Q16 * error;
    i = clamp32(ax.integral + KI_Q16 * clamp32(error, -INTEGRAL_CLAMP / KI_Q16,
                                                INTEGRAL_CLAMP / KI_Q16),
                -INTEGRAL_CLAMP, INTEGRAL_CLAMP);
    u = p / Q + i / Q;
    if ((u > DRIVE_MAX && error > 0) || (u < -DRIVE_MAX && error < 0)) {
        i = ax.integral;
        u = p / Q + i / Q;
    }
    ax.integral = i;
    return (int16_t)clamp32(u, -DRIVE_MAX, DRIVE_MAX);
}

static uint16_t speed_register(void);

/* The alpha-beta tracker (alpha 1/4, beta 1/32) on a reading z (um) dt_us after the last. */
static void track(int32_t z, uint32_t dt_us)
{
    int32_t predicted, residual;
    if (!ax.seen || dt_us == 0) {
        ax.position = z;
        ax.speed = 0;
        ax.speed_reg = 0;
        return;
    }
    if (dt_us > 5 * PERIOD_US)
        dt_us = 5 * PERIOD_US;
    predicted = ax.position + (ax.speed / 10) * (int32_t)(dt_us / 100u) / 1000;
    residual = clamp32(z - predicted, -50000, 50000);
    ax.position = predicted + residual / 4;
    ax.speed = clamp32(ax.speed + residual * 31250 / (int32_t)dt_us,
                       -SPEED_CLAMP_UMS, SPEED_CLAMP_UMS);
    ax.speed_reg = speed_register();
}

static void control(int32_t z, uint32_t dt_us)
{
    if (!torque_on()) {
        ax.driving = 0;
        ax.integral = 0;
        drive(0);
        return;
    }
    if (!ax.driving) {              /* torque just came on: set out from here */
        ax.driving = 1;
        ax.reference = ax.position;
        ax.integral = 0;
    }
    ramp(dt_us);
    drive(pi_drive(ax.reference - z));
}

static void reading(int32_t echo_us, uint32_t now_us)
{
    int32_t z = (echo_us * 343 + 1) / 2;         /* um: 171.5 um per us of echo */
    uint32_t dt = since(now_us, ax.sample_at);
    ax.echo = (uint16_t)echo_us;
    ax.length = (uint16_t)(((uint32_t)echo_us * 1715u + 500u) / 1000u);   /* 0.1 mm, half up */
    track(z, dt);
    ax.seen = 1;
    ax.sample_at = now_us;
    if (!ax.goal_known) {           /* power-up: the goal is where the axis is */
        table_put16(REG_PRISMATIC_GOAL, ax.length);
        ax.goal_known = 1;
    }
    control(z, dt);
    axis_refresh(REG_PRISMATIC_PRESENT, REG_MOVING + 1, now_us);
}

static void trigger(uint32_t now_us)
{
    /* on the 20 ms grid, unless a lost echo or a late call has left it behind */
    if (ax.seen && since(now_us, ax.trigger_at) < 2 * PERIOD_US)
        ax.trigger_at += PERIOD_US;
    else
        ax.trigger_at = now_us;
    ax.waiting = 1;
    hal_sonar_trigger();
}

/* Power-up, or RESET with the table at its factory values. A reading younger than two
 * periods is the axis' present length (RESET): the goal is set from it at once; at
 * power-up (no reading yet) the first reading sets it. */
void axis_init(uint8_t has_axis, uint32_t now_us)
{
    uint8_t fresh = ax.seen && ax.has_axis == (has_axis ? 1 : 0)
                    && since(now_us, ax.sample_at) < 2 * PERIOD_US;
    ax.has_axis = has_axis ? 1 : 0;
    ax.driving = 0;
    ax.integral = 0;
    ax.drive = 0;
    hal_motor(0);
    if (!fresh) {
        ax.waiting = ax.seen = 0;
        ax.trigger_at = ax.sample_at = now_us;
        ax.reference = ax.position = ax.speed = 0;
        ax.speed_reg = 0;
        ax.length = ax.echo = 0;
    }
    ax.goal_known = 0;
    if (ax.has_axis && ax.seen) {
        table_put16(REG_PRISMATIC_GOAL, ax.length);
        ax.goal_known = 1;
    }
    axis_refresh(REG_PRISMATIC_PRESENT, REG_MOVING + 1, now_us);
}

uint8_t axis_check(const uint8_t *trial, uint8_t start, uint8_t end)
{
    uint16_t goal, lower, upper;
    if (start >= REG_PRISMATIC_SPEED + 2 || end <= REG_PRISMATIC_GOAL)
        return 0;                   /* neither the goal nor the speed */
    if (!ax.has_axis)
        return ERR_RANGE;           /* nothing to drive */
    if (start >= REG_PRISMATIC_GOAL + 2)
        return 0;                   /* the speed alone */
    goal = le16(trial + REG_PRISMATIC_GOAL);
    lower = le16(trial + REG_PRISMATIC_LOWER_LIMIT);
    upper = le16(trial + REG_PRISMATIC_UPPER_LIMIT);
    return (goal < lower || goal > upper) ? ERR_ANGLE_LIMIT : 0;
}

void axis_written(uint8_t start, uint8_t end, uint32_t now_us)
{
    if (!ax.has_axis)
        return;
    if (start < REG_PRISMATIC_GOAL + 2 && end > REG_PRISMATIC_GOAL)
        ax.goal_known = 1;          /* a host's goal: the first reading keeps it */
    if (start <= REG_TORQUE_ENABLE && end > REG_TORQUE_ENABLE && !torque_on()) {
        ax.driving = 0;             /* torque off: the motor stops now, not at the reading */
        ax.integral = 0;
        drive(0);
    }
    (void)now_us;
}

void axis_step(uint32_t now_us)
{
    int32_t echo;
    if (!ax.has_axis)
        return;
    if (!torque_on() && ax.drive != 0) {    /* any path to torque off (RESET, ACTION) */
        ax.driving = 0;
        drive(0);
    }
    if (!ax.waiting) {
        if (!ax.seen || since(now_us, ax.trigger_at) >= PERIOD_US)
            trigger(now_us);
        return;
    }
    echo = hal_sonar_echo_us();
    if (echo >= ECHO_MIN_US && echo <= ECHO_MAX_US) {
        ax.waiting = 0;
        reading(echo, now_us);
    } else if (echo >= 0 || since(now_us, ax.trigger_at) >= ECHO_TIMEOUT_US) {
        ax.waiting = 0;             /* no object in range, or no echo: stop, keep the rest */
        drive(0);
        ax.driving = 0;
    }
}

static uint16_t speed_register(void)
{
    int32_t s = ax.speed < 0 ? -ax.speed : ax.speed;
    uint32_t v = ((uint32_t)s + 50u) / 100u;    /* um/s -> 0.1 mm/s, half up */
    if (v > 0x3FFu)
        v = 0x3FFu;
    return (uint16_t)(v | (ax.speed < 0 && v ? DIRECTION_BIT : 0u));
}

static uint8_t moving(void)
{
    int32_t target, error;
    if (!ax.has_axis || !torque_on() || !ax.seen)
        return 0;
    target = target_um();
    error = target - ax.position;
    if (ax.driving && ax.reference != target)
        return 1;                   /* the reference still ramps */
    return (error > ARRIVED_UM || error < -ARRIVED_UM) ? 1 : 0;
}

void axis_refresh(uint8_t start, uint8_t end, uint32_t now_us)
{
    (void)now_us;
    if (end <= REG_PRISMATIC_PRESENT || start > REG_MOVING)
        return;
    table_put16(REG_PRISMATIC_PRESENT, ax.has_axis ? ax.length : 0);
    table_put16(REG_PRISMATIC_PRESENT_SPEED, ax.has_axis ? ax.speed_reg : 0);
    table_put16(REG_ECHO_TIME, ax.has_axis ? ax.echo : 0);
    table_mem[REG_MOVING] = moving();
}
