# The host build (`make host`): the portable core on pseudo-terminals, with the
# simulated axis, as build/host/armlab-board; and the simulated axis alone as a shared
# library (build/host/libaxis_plant.so) for the tests to load with ctypes.

HOST_DIR    := $(BUILD)/host
# the core's sources as mk/core.mk lists them (every core/*.c when it is absent)
HOST_CORE   := $(or $(CORE_SRC),$(sort $(wildcard core/*.c)))
HOST_SRC    := $(HOST_CORE) hal/posix/posix_hal.c hal/posix/main.c sim/axis_plant.c
HOST_OBJ    := $(patsubst %.c,$(HOST_DIR)/%.o,$(HOST_SRC))
HOST_CFLAGS := $(CFLAGS_COMMON) -O2 -Isim -Ihal/posix -MMD -MP

.PHONY: host
all: host
host: $(HOST_DIR)/armlab-board $(HOST_DIR)/libaxis_plant.so

$(HOST_DIR)/armlab-board: $(HOST_OBJ)
	$(CC) -o $@ $^ -lm

$(HOST_DIR)/libaxis_plant.so: sim/axis_plant.c sim/axis_plant.h
	$(CC) $(CFLAGS_COMMON) -O2 -fPIC -shared -o $@ sim/axis_plant.c -lm

$(HOST_DIR)/%.o: %.c
	@mkdir -p $(dir $@)
	$(CC) $(HOST_CFLAGS) -c $< -o $@

-include $(HOST_OBJ:.o=.d)
