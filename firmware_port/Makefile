# Host and target builds of the firmware core.
#   make -C firmware_port host     strict host build (warnings are errors) + the trace driver
#   make -C firmware_port asan     the trace driver with -fsanitize=address,undefined
#   make -C firmware_port target   Cortex-M7 cross build, libc-free check, size report
#   make -C firmware_port image    Teensy 4.1 board image (board/): ELF + Intel hex, size per memory region
#   make -C firmware_port qemu     the core on a Cortex-M7 under qemu-system-arm (mps2-an500): qemu/
#   make -C firmware_port boardsim board/main.c + hal.c on the host over board/sim_board.c (fail-safe tests)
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
            psf_hal_write_pwm psf_hal_init psf_hal_watchdog_start psf_hal_outputs_off psf_hal_tick_done \
            psf_hal_link_poll psf_hal_report_init_fault

.PHONY: all host asan target image qemu boardsim clean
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

# ---- libFuzzer harnesses (fuzz/, issue 12 item 4): the core under clang's fuzzer, ASan and UBSan; any UB or a
# broken invariant aborts. `make fuzz` builds them; `make fuzz-full` is the long run (FUZZ_RUNS inputs each,
# fixed seed; each harness prints its inputs and ticks at exit); the test suite runs a short fixed-seed one.
FUZZ_CC ?= clang
FUZZ_CFLAGS := -std=c99 -gline-tables-only -O1 $(FP) -Iinclude -fsanitize=fuzzer,address,undefined,float-divide-by-zero \
               -fno-sanitize-recover=all -fno-omit-frame-pointer
FUZZ_RUNS ?= 300000
# inputs up to 8 KiB (~2000 finger ticks) from the start (-len_control=0); fuzz/seeds/ holds one plain grasp
# per threshold preset, so that mutations start from runs that reach contact, loading and holding
FUZZ_ARGS ?= -seed=1 -max_len=8192 -len_control=0 -rss_limit_mb=1024
.PHONY: fuzz fuzz-full
fuzz: $(BUILD)/fuzz/fuzz_finger $(BUILD)/fuzz/fuzz_hand
$(BUILD)/fuzz:
	mkdir -p $@
$(BUILD)/fuzz/%: fuzz/%.c fuzz/fuzz_common.h $(CORE) include/psf_fw.h include/psf_tables.h | $(BUILD)/fuzz
	$(FUZZ_CC) $(FUZZ_CFLAGS) -o $@ fuzz/$*.c $(CORE)
fuzz-full: fuzz
	mkdir -p $(BUILD)/fuzz/corpus_finger $(BUILD)/fuzz/corpus_hand
	$(BUILD)/fuzz/fuzz_finger $(FUZZ_ARGS) -runs=$(FUZZ_RUNS) -print_final_stats=1 $(BUILD)/fuzz/corpus_finger fuzz/seeds/finger
	$(BUILD)/fuzz/fuzz_hand $(FUZZ_ARGS) -runs=$(FUZZ_RUNS) -print_final_stats=1 $(BUILD)/fuzz/corpus_hand fuzz/seeds/hand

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

# ---- Teensy 4.1 board image (board/, linker script board/teensy41.ld) ----
# Linked with -nostdlib: no libc, no libgcc, no crt0; an undefined symbol is a link error, so the image is
# libc-free by construction. The size report gives flash (image length incl. boot headers and .data's load
# image) and DTCM (.data + .bss: the core's state) against their regions.
BOARD_C := board/startup.c board/boot_header.c board/clocks.c board/tick.c board/pwm.c board/sensors.c board/ads1015.c \
           board/quad.c board/calrec.c board/link.c board/hal.c board/main.c \
           src/psf_frame.c
IMAGE := $(BUILD)/image/psf_teensy41.elf
image: | $(BUILD)/image
	@set -e; objs=""; for s in $(CORE) $(BOARD_C); do \
	    o=$(BUILD)/image/$$(basename $$s .c).o; \
	    $(ARM_CC) $(ARM_CFLAGS) -Iboard -c $$s -o $$o; objs="$$objs $$o"; done; \
	$(ARM_CC) -mcpu=cortex-m7 -mthumb -mfpu=fpv5-d16 -mfloat-abi=hard -c board/reset.S -o $(BUILD)/image/reset.o; \
	$(ARM_CC) -mcpu=cortex-m7 -mthumb -mfpu=fpv5-d16 -mfloat-abi=hard -nostdlib -nostartfiles -T board/teensy41.ld \
	    -Wl,--gc-sections -Wl,-Map=$(BUILD)/image/psf_teensy41.map -o $(IMAGE) $(BUILD)/image/reset.o $$objs; \
	arm-none-eabi-objcopy -O ihex $(IMAGE) $(BUILD)/image/psf_teensy41.hex; \
	sym() { $(ARM_NM) $(IMAGE) | awk -v n=$$1 '$$3 == n {print "0x" $$1}'; }; \
	flash=$$(( $$(sym __flash_image_len) )); bss0=$$(( $$(sym __data_start) )); bss1=$$(( $$(sym __bss_end) )); \
	echo "image $(IMAGE)"; \
	echo "region FLASH used $$flash of $$((7932 * 1024)) bytes (boot headers, vectors, code, tables, .data load)"; \
	echo "region CALIB 4096 bytes at $$(sym __calib_start) (the calibration record's sector, not in the image)"; \
	echo "region DTCM used $$((bss1 - bss0)) of $$((128 * 1024)) bytes (.data + .bss), stack $$((0x20020000 - bss1)) bytes"; \
	echo "region ITCM used 0 of $$((128 * 1024)) bytes; OCRAM2 used 0 of $$((512 * 1024)) bytes"; \
	$(ARM_SIZE) -A -x $(IMAGE) | awk 'NR > 2 && $$2 > 0 && $$1 !~ /^\.(debug|ARM\.attributes|comment)/'
$(BUILD)/image:
	mkdir -p $@

# ---- the core on a Cortex-M7 under QEMU (qemu/, linker script qemu/mps2_an500.ld) ----
# The same core sources and ARM_CFLAGS as `target` (-mcpu=cortex-m7 -mfpu=fpv5-d16 -mfloat-abi=hard, the
# FP flags), linked -nostdlib for qemu-system-arm -M mps2-an500, plus the same replay (qemu/psf_replay.c)
# built for the host. With TRACE=file (trace_io.write_binary's format) both run it and must write the same
# bytes; the test (tests/test_board_image.py) does this for the golden traces.
QEMU_C := qemu/startup.c qemu/semihost.c qemu/main.c qemu/psf_replay.c
QEMU_ELF := $(BUILD)/qemu/psf_replay_m7.elf
QEMU_RUN = qemu-system-arm -M mps2-an500 -nographic -monitor none -serial none \
           -semihosting-config enable=on,target=native,arg=psf_replay_m7,arg=$(1),arg=$(2) -kernel $(QEMU_ELF)
qemu: | $(BUILD)/qemu
	@set -e; objs=""; for s in $(CORE) $(QEMU_C); do \
	    o=$(BUILD)/qemu/$$(basename $$s .c).o; \
	    $(ARM_CC) $(ARM_CFLAGS) -Iqemu -c $$s -o $$o; objs="$$objs $$o"; done; \
	$(ARM_LD) -r -o $(BUILD)/qemu/psf_core.o $(BUILD)/qemu/psf_finger.o $(BUILD)/qemu/psf_hand.o \
	    $(BUILD)/qemu/psf_tables.o; \
	core_undef=$$($(ARM_NM) -u $(BUILD)/qemu/psf_core.o | awk '{print $$2}'); \
	if [ -n "$$core_undef" ]; then echo "core needs symbols from outside (soft-float/libc): $$core_undef"; exit 1; fi; \
	$(ARM_CC) -mcpu=cortex-m7 -mthumb -mfpu=fpv5-d16 -mfloat-abi=hard -nostdlib -nostartfiles \
	    -T qemu/mps2_an500.ld -Wl,--gc-sections -o $(QEMU_ELF) $$objs; \
	$(CC) $(HOST_CFLAGS) -Iqemu -o $(BUILD)/qemu/psf_replay_host $(CORE) qemu/psf_replay.c qemu/psf_replay_host.c; \
	echo "qemu: $(QEMU_ELF) and $(BUILD)/qemu/psf_replay_host built; core undefined symbols: none"
	@if [ -n "$(TRACE)" ]; then set -e; \
	    $(BUILD)/qemu/psf_replay_host $(TRACE) $(BUILD)/qemu/host.out; \
	    $(call QEMU_RUN,$(abspath $(TRACE)),$(abspath $(BUILD))/qemu/m7.out); \
	    cmp $(BUILD)/qemu/host.out $(BUILD)/qemu/m7.out; \
	    echo "qemu: $(TRACE): Cortex-M7 output bit-identical to the host's ($$(wc -c < $(BUILD)/qemu/host.out) bytes)"; fi
$(BUILD)/qemu:
	mkdir -p $@

# ---- board/main.c and board/hal.c on the host, over board/sim_board.c (scripted link, minimal plant) ----
boardsim: $(BUILD)/host/psf_board_sim
$(BUILD)/host/psf_board_sim: $(CORE) src/psf_frame.c board/hal.c board/main.c board/sim_board.c board/board.h \
                             board/calrec.c board/calrec.h include/psf_fw.h include/psf_hal.h include/psf_frame.h | $(BUILD)/host
	$(CC) $(HOST_CFLAGS) -Iboard -o $@ $(CORE) src/psf_frame.c board/hal.c board/main.c board/sim_board.c board/calrec.c

clean:
	rm -rf $(BUILD)
