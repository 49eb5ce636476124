# The portable core: its unit tests (test), the same and the parser fuzz under
# AddressSanitizer/UndefinedBehaviorSanitizer (asan, fuzz), the core on the mock machine
# as a shared library for ctypes (lib), the core compiled for the ATmega2560 (avr-core),
# and the control table regenerated from armlab's TOML (table).

.PHONY: test asan fuzz lib avr-core table
all: test lib

CORE_SRC   := $(sort $(wildcard core/*.c))
CORE_HDR   := $(wildcard core/*.h) $(wildcard hal/*.h) hal/mock/mock_hal.h
MOCK_SRC   := hal/mock/mock_hal.c
TEST_SUITES := $(sort $(wildcard tests/test_*.c))
TEST_SRC   := tests/runner.c tests/check.c tests/board_util.c $(TEST_SUITES)
TEST_HDR   := $(wildcard tests/*.h)
CORE_TEST_CFLAGS := $(CFLAGS_COMMON) -Ihal/mock -Itests -I$(BUILD)/test -O1 -g
SAN_FLAGS  := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
FUZZ_BYTES ?= 10000000

# every tests/test_NAME.c defines void suite_test_NAME(void); the runner calls them all
$(BUILD)/test/suites.h: $(TEST_SUITES) mk/core.mk
	@mkdir -p $(@D)
	@printf '%s\n' $(foreach s,$(TEST_SUITES),'SUITE(suite_$(basename $(notdir $(s))))') > $@

$(BUILD)/test/runner: $(CORE_SRC) $(MOCK_SRC) $(TEST_SRC) $(CORE_HDR) $(TEST_HDR) $(BUILD)/test/suites.h
	$(CC) $(CORE_TEST_CFLAGS) -o $@ $(CORE_SRC) $(MOCK_SRC) $(TEST_SRC)

$(BUILD)/asan/runner: $(CORE_SRC) $(MOCK_SRC) $(TEST_SRC) $(CORE_HDR) $(TEST_HDR) $(BUILD)/test/suites.h
	@mkdir -p $(@D)
	$(CC) $(CORE_TEST_CFLAGS) $(SAN_FLAGS) -o $@ $(CORE_SRC) $(MOCK_SRC) $(TEST_SRC)

$(BUILD)/asan/fuzz: $(CORE_SRC) $(MOCK_SRC) tests/fuzz.c $(CORE_HDR)
	@mkdir -p $(@D)
	$(CC) $(CORE_TEST_CFLAGS) $(SAN_FLAGS) -o $@ $(CORE_SRC) $(MOCK_SRC) tests/fuzz.c

test: $(BUILD)/test/runner
	$(BUILD)/test/runner

asan: $(BUILD)/asan/runner $(BUILD)/asan/fuzz
	$(BUILD)/asan/runner
	$(BUILD)/asan/fuzz $(FUZZ_BYTES)

fuzz: $(BUILD)/asan/fuzz
	$(BUILD)/asan/fuzz $(FUZZ_BYTES)

lib: $(BUILD)/lib/libarmlab_board.so
$(BUILD)/lib/libarmlab_board.so: $(CORE_SRC) $(MOCK_SRC) $(CORE_HDR)
	@mkdir -p $(@D)
	$(CC) $(CFLAGS_COMMON) -Ihal/mock -O2 -fPIC -shared -o $@ $(CORE_SRC) $(MOCK_SRC)

# The core and the mock for the ATmega2560, linked with a main loop that runs the board:
# it proves the core builds for the AVR (int is 16 bits there) with warnings as errors.
AVR_CORE_FLAGS := $(CFLAGS_COMMON) -Ihal/mock -mmcu=atmega2560 -Os
avr-core: $(BUILD)/avr-core/core-m2560.elf
$(BUILD)/avr-core/core-m2560.elf: $(CORE_SRC) $(MOCK_SRC) tests/avr_core_main.c $(CORE_HDR)
	@mkdir -p $(@D)
	$(AVR_CC) $(AVR_CORE_FLAGS) -o $@ $(CORE_SRC) $(MOCK_SRC) tests/avr_core_main.c
	avr-size $@

table:
	python3 tools/gen_table.py --out core/control_table_gen.h
