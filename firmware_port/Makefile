# Host and target builds of the firmware core.
#   make -C firmware_port host     strict host build (warnings are errors) + the trace driver
#   make -C firmware_port asan     the trace driver with -fsanitize=address,undefined
#   make -C firmware_port target   Cortex-M7 cross build, libc-free check, size report
BUILD ?= build
CORE := src/psf_finger.c src/psf_hand.c src/psf_tables.c
WARN := -std=c99 -pedantic -Wall -Wextra -Werror -Wdouble-promotion -Wconversion -Wshadow -Wstrict-prototypes
# float rounding as numpy float32: every operation rounded on its own (no FMA contraction, no fast-math);
# no errno from sqrtf, so the square root is one instruction (it changes no result)
FP := -ffp-contract=off -fno-fast-math -fno-math-errno
HOST_CFLAGS := $(WARN) -O2 $(FP) -Iinclude
ASAN_CFLAGS := $(WARN) -O1 -g $(FP) -Iinclude -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer

ARM_CC := arm-none-eabi-gcc
ARM_LD := arm-none-eabi-ld
ARM_NM := arm-none-eabi-nm
ARM_SIZE := arm-none-eabi-size
# -fno-tree-loop-distribute-patterns: the buffer-clearing loops stay loops instead of memset calls
ARM_CFLAGS := -mcpu=cortex-m7 -mthumb -mfpu=fpv5-d16 -mfloat-abi=hard -Os $(WARN) -ffreestanding $(FP) \
              -fno-tree-loop-distribute-patterns -ffunction-sections -fdata-sections -fstack-usage -Iinclude
# the only symbols the board main may leave open: the board support package's HAL
HAL_SYMS := psf_hal_calibration psf_hal_cmc_target psf_hal_hand_command psf_hal_host_command psf_hal_metres_per_count \
            psf_hal_read_adc psf_hal_read_encoder psf_hal_report psf_hal_report_grasp psf_hal_wait_tick \
            psf_hal_write_pwm

.PHONY: all host asan target clean
all: host

$(BUILD)/host:
	mkdir -p $@
$(BUILD)/asan:
	mkdir -p $@
$(BUILD)/target:
	mkdir -p $@

host: $(BUILD)/host/psf_trace
$(BUILD)/host/psf_trace: $(CORE) host/psf_trace_main.c include/psf_fw.h include/psf_tables.h | $(BUILD)/host
	$(CC) $(HOST_CFLAGS) -o $@ $(CORE) host/psf_trace_main.c

asan: $(BUILD)/asan/psf_trace
$(BUILD)/asan/psf_trace: $(CORE) host/psf_trace_main.c include/psf_fw.h include/psf_tables.h | $(BUILD)/asan
	$(CC) $(ASAN_CFLAGS) -o $@ $(CORE) host/psf_trace_main.c

target: | $(BUILD)/target
	@set -e; objs=""; for s in $(CORE) board/main.c; do \
	    o=$(BUILD)/target/$$(basename $$s .c).o; \
	    $(ARM_CC) $(ARM_CFLAGS) -c $$s -o $$o; objs="$$objs $$o"; done; \
	$(ARM_LD) -r -o $(BUILD)/target/psf_core.o $(BUILD)/target/psf_finger.o $(BUILD)/target/psf_hand.o \
	    $(BUILD)/target/psf_tables.o; \
	$(ARM_LD) -r -o $(BUILD)/target/firmware.o $$objs; \
	core_undef=$$($(ARM_NM) -u $(BUILD)/target/psf_core.o | awk '{print $$2}'); \
	if [ -n "$$core_undef" ]; then echo "core needs symbols from outside (libc/libgcc): $$core_undef"; exit 1; fi; \
	fw_undef=$$($(ARM_NM) -u $(BUILD)/target/firmware.o | awk '{print $$2}'); \
	for s in $$fw_undef; do case " $(HAL_SYMS) " in *" $$s "*) ;; \
	    *) echo "firmware needs $$s, which is neither the core nor the HAL"; exit 1;; esac; done; \
	echo "undefined symbols: core none; firmware only the HAL: $$(echo $$fw_undef)"; \
	$(ARM_SIZE) $(BUILD)/target/psf_core.o $(BUILD)/target/firmware.o

clean:
	rm -rf $(BUILD)
