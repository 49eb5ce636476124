# The board's firmware: `make test` (unit tests on the host), `make asan` (the same and the
# parser fuzz under AddressSanitizer/UndefinedBehaviorSanitizer), `make lib` (the core on
# the mock machine as a shared library, for the differential tests), `make host` (the
# host build on pseudo-terminals), `make avr` (the ATmega2560 image), `make harness` (the
# simavr harness that runs the image on ptys), `make all`. Warnings are errors everywhere.
# Each part's rules are in mk/*.mk; everything is built under build/.

CC      ?= gcc
AVR_CC  ?= avr-gcc
BUILD   := build
CSTD    := -std=c99 -pedantic
WARN    := -Wall -Wextra -Werror
CFLAGS_COMMON := $(CSTD) $(WARN) -Icore -Ihal

.PHONY: all clean
all:

include $(sort $(wildcard mk/*.mk))

clean:
	rm -rf $(BUILD)
