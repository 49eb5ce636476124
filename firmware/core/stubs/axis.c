/* Placeholder for a build without core/axis.c (the Makefile uses it only then): no axis
 * behaviour at all. */
#include "axis.h"

void axis_init(uint8_t has_axis, uint32_t now_us) { (void)has_axis; (void)now_us; }
uint8_t axis_check(const uint8_t *trial, uint8_t start, uint8_t end)
{
    (void)trial; (void)start; (void)end;
    return 0;
}
void axis_written(uint8_t start, uint8_t end, uint32_t now_us)
{
    (void)start; (void)end; (void)now_us;
}
void axis_step(uint32_t now_us) { (void)now_us; }
void axis_refresh(uint8_t start, uint8_t end, uint32_t now_us)
{
    (void)start; (void)end; (void)now_us;
}
