/*
 * The board's portable core: what the controller board between the PC and the servos
 * does, on any machine that implements hal/hal.h.
 *
 * Device mode: a Dynamixel Protocol 1.0 device at ID 100 (model number 2816) with its own
 * control table (the prismatic axis, its ultrasonic sensor, the gripper), and a bridge:
 * every packet for another ID goes to the servo bus and the servo's status comes back.
 * Legacy mode: the founding document's byte protocol ('P'..'U', 0x01..0x08) at
 * 115200 baud, for hosts that still speak it.
 *
 * Use: board_init() once, then board_step() forever (the AVR's main loop; the host
 * build's loop; a test calls it as often as it likes). No heap, no floats.
 */
#ifndef ARMLAB_BOARD_H
#define ARMLAB_BOARD_H

#include <stdbool.h>
#include <stdint.h>

enum board_mode { BOARD_DEVICE = 0, BOARD_LEGACY = 1 };

struct board_config {
    uint8_t mode;                   /* enum board_mode */
    uint8_t has_axis;               /* 1: the prismatic axis is fitted (the SCARA's board);
                                       0: its registers read 0, goal/speed writes are refused */
    uint32_t reply_timeout_us;      /* the bridge's wait for a servo's status after the
                                       instruction has left; 0: the default */
};

void board_init(const struct board_config *config);  /* power-up: EEPROM from NV storage
                                                         (factory values if blank), RAM
                                                         defaults, both links opened */
void board_step(void);              /* one pass of the main loop; returns promptly */
bool board_busy(void);              /* a packet, a bridged reply or a delayed status pending */

#endif
