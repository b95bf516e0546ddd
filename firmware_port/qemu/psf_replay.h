/* Trace replay shared by the host build and the Cortex-M7 build under QEMU: the same C reads a PSFT trace
 * (format in host/psf_trace_main.c, written by trace_io.write_binary) and writes every tick's outputs, so
 * that the two output files can be compared byte for byte (float bits, not tolerances).
 *
 * Output (little endian, 32-bit words): "PSFO", version 1, mode, channels, ticks; then per tick and
 * channel: duty (float bits), state, n_events, n_events x (tick, event), the pause input the channel got
 * (hand mode; 0 in finger mode), the 14 estimate fields in psf_est_t order (floats as bits, the two
 * int32 as is); in hand mode then the CMC duty (float bits).
 *
 * Thresholds: the trace carries one 4-byte word per field of the Python Thresholds dataclass (their number
 * follows from the trace's size). The replay reads the first 24 (window .. max_counts_per_tick, the fields
 * every version of psf_thresholds_t begins with, in order) and keeps the C defaults for any later field
 * (the supervision thresholds appended in issue 12), skipping their words: the golden traces use the
 * defaults there. The test checks the events against the Python model, which catches a mismatch. */
#ifndef PSF_REPLAY_H
#define PSF_REPLAY_H

#include <stdint.h>

typedef struct {
    /* read exactly n bytes into buf; 0 on success */
    int (*read)(void *ctx, uint8_t *buf, uint32_t n);
    /* write n bytes; 0 on success */
    int (*write)(void *ctx, const uint8_t *buf, uint32_t n);
    void *ctx;
    uint32_t size; /* the trace's length [bytes]: fixes how many threshold words it carries */
} psf_replay_io_t;

/* 0 on success; 2 for a malformed trace or a refused configuration, 3 for a write error. */
int psf_replay_run(const psf_replay_io_t *io);

#endif
