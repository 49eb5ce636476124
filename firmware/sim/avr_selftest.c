/*
 * A small ATmega2560 image of the hardware layer alone, no core: it proves the simavr
 * harness's links and pins (tests/test_firmware_simavr.py runs it).
 *
 * Jumper open (device): a byte pump at 1 Mbps both ways, the PC's bytes sent to the bus
 * in bursts (a gap of 100 us ends one), the bus's bytes back to the PC; the gripper at
 * 1500 us; the SRF05 triggered every 20 ms.
 * Jumper to GND (--legacy): a monitor at 115200 baud: 'M' answers the last echo (us,
 * 4 bytes little endian), the supply (0.1 V) and the motor drive set ('F' +128, 'B'
 * -128, 'S' 0, one byte); 'G' L H sets the gripper's width in us.
 */
#include "avr_hal.h"
#include "hal.h"

static int16_t drive;

static void monitor(int c)
{
    static uint8_t grip[2];
    static uint8_t want;
    if (want) {
        grip[2 - want] = (uint8_t)c;
        if (--want == 0) {
            hal_gripper_pulse((uint16_t)(grip[0] | (grip[1] << 8)));
        }
        return;
    }
    if (c == 'M') {
        int32_t echo = hal_sonar_echo_us();
        uint8_t out[6] = {(uint8_t)echo, (uint8_t)(echo >> 8), (uint8_t)(echo >> 16),
                          (uint8_t)(echo >> 24), hal_supply_decivolts(), (uint8_t)drive};
        hal_pc_write(out, sizeof out);
    } else if (c == 'F' || c == 'B' || c == 'S') {
        drive = c == 'F' ? 128 : (c == 'B' ? -128 : 0);
        hal_motor(drive);
    } else if (c == 'G') {
        want = 2;
    }
}

int main(void)
{
    hal_avr_init();
    bool legacy = hal_avr_legacy_jumper();
    hal_pc_begin(legacy ? 115200UL : 1000000UL);
    hal_bus_begin(1000000UL);
    hal_gripper_pulse(1500);
    uint8_t burst[300];
    uint16_t n = 0;
    uint32_t last_pc = hal_micros(), last_ping = last_pc;
    for (;;) {
        uint32_t now = hal_micros();
        if ((uint32_t)(now - last_ping) >= 20000u) {
            last_ping = now;
            hal_sonar_trigger();
        }
        int c = hal_pc_read();
        if (c >= 0 && legacy) {
            monitor(c);
        } else if (c >= 0) {
            if (n < sizeof burst) {
                burst[n++] = (uint8_t)c;
            }
            last_pc = now;
        } else if (n && (uint32_t)(now - last_pc) >= 100u) {
            hal_bus_write(burst, n);
            n = 0;
        }
        int b = hal_bus_read();
        if (b >= 0) {
            uint8_t one = (uint8_t)b;
            hal_pc_write(&one, 1);
        }
    }
}
