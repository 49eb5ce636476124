# The ATmega2560 build (`make avr`: build/avr/armlab-board-m2560.elf and .hex, and the
# flash and RAM report) and the simavr harness that runs it on ptys (`make harness`:
# build/sim/armlab-board-simavr). `make avr-selftest` builds a small image of the
# hardware layer alone (no core) that proves the harness's links and pins.

AVR_MCU     := atmega2560
AVR_F_CPU   := 16000000UL
AVR_OBJCOPY ?= avr-objcopy
AVR_SIZE    ?= avr-size
AVR_CFLAGS  := $(CFLAGS_COMMON) -Ihal/avr -mmcu=$(AVR_MCU) -DF_CPU=$(AVR_F_CPU) -Os \
               -ffunction-sections -fdata-sections
AVR_LDFLAGS := -mmcu=$(AVR_MCU) -Wl,--gc-sections

AVR_HAL_SRC := hal/avr/uart.c hal/avr/timers.c hal/avr/board_io.c
# the core's sources are mk/core.mk's CORE_SRC (included after this file: the rules below
# expand it in a second pass)
AVR_ELF     := $(BUILD)/avr/armlab-board-m2560.elf
AVR_HEX     := $(AVR_ELF:.elf=.hex)
AVR_SELFTEST := $(BUILD)/avr/hal-selftest-m2560.elf

SIMAVR_PKG    := simavr simavrparts
SIMAVR_CFLAGS := $(patsubst -I%,-isystem %,$(shell pkg-config --cflags $(SIMAVR_PKG) 2>/dev/null))
SIMAVR_LIBS   := $(shell pkg-config --libs $(SIMAVR_PKG) 2>/dev/null) -lelf -lm
HARNESS       := $(BUILD)/sim/armlab-board-simavr
HARNESS_SRC   := sim/simavr_harness.c sim/simavr_links.c sim/simavr_pins.c sim/simavr_watch.c \
                 sim/axis_plant.c
HARNESS_HDR   := sim/simavr_harness.h sim/axis_plant.h

.PHONY: avr harness avr-selftest
all: avr harness

avr: $(AVR_HEX)
	$(AVR_SIZE) -C --mcu=$(AVR_MCU) $(AVR_ELF)

.SECONDEXPANSION:
$(AVR_ELF): $$(CORE_SRC) $(AVR_HAL_SRC) hal/avr/main.c $(wildcard core/*.h) \
            hal/hal.h $(wildcard hal/avr/*.h)
	@mkdir -p $(@D)
	$(AVR_CC) $(AVR_CFLAGS) $(AVR_LDFLAGS) -o $@ $(CORE_SRC) $(AVR_HAL_SRC) hal/avr/main.c

$(AVR_HEX): $(AVR_ELF)
	$(AVR_OBJCOPY) -O ihex -R .eeprom $< $@

avr-selftest: $(AVR_SELFTEST)

$(AVR_SELFTEST): $(AVR_HAL_SRC) sim/avr_selftest.c hal/hal.h $(wildcard hal/avr/*.h)
	@mkdir -p $(@D)
	$(AVR_CC) $(AVR_CFLAGS) $(AVR_LDFLAGS) -o $@ $(AVR_HAL_SRC) sim/avr_selftest.c

harness: $(HARNESS)

# simavr's own headers are not -pedantic clean: they are system headers here
$(HARNESS): $(HARNESS_SRC) $(HARNESS_HDR)
	@mkdir -p $(@D)
	$(CC) $(CFLAGS_COMMON) -D_GNU_SOURCE -Isim $(SIMAVR_CFLAGS) -O2 -o $@ \
	    $(HARNESS_SRC) $(SIMAVR_LIBS)
