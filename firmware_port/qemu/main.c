/* The core on a Cortex-M7 under qemu-system-arm -M mps2-an500: replays a trace (psf_replay.c) read and
 * written through semihosting. Command line (QEMU's -semihosting-config arg=...): PROGRAM TRACE OUT.
 * Tests the core's code generation and FPU arithmetic on the target ISA, not the Teensy's startup
 * (board/ has that; the MPS2 board has neither FlexSPI nor the RT1062's peripherals). */
#include <stdint.h>

#include "psf_replay.h"
#include "semihost.h"

#define CMDLINE 1024u

typedef struct {
    int32_t in;
    int32_t out;
} handles_t;

static int rd(void *ctx, uint8_t *buf, uint32_t n)
{
    return semi_read(((handles_t *)ctx)->in, buf, n) == 0 ? 0 : -1;
}

static int wr(void *ctx, const uint8_t *buf, uint32_t n)
{
    return semi_write(((handles_t *)ctx)->out, buf, n) == 0 ? 0 : -1;
}

/* Splits buf at spaces in place; returns the number of words (at most max). */
static uint32_t split(char *buf, char **word, uint32_t max)
{
    uint32_t n = 0u;
    char *p = buf;
    while (*p != '\0' && n < max) {
        while (*p == ' ') {
            *p++ = '\0';
        }
        if (*p == '\0') {
            break;
        }
        word[n++] = p;
        while (*p != '\0' && *p != ' ') {
            ++p;
        }
    }
    return n;
}

int main(void)
{
    static char cmdline[CMDLINE];
    char *word[4];
    handles_t h;
    int32_t size;
    psf_replay_io_t io;
    int rc;
    if (semi_cmdline(cmdline, CMDLINE) != 0 || split(cmdline, word, 4u) != 3u) {
        semi_puts("usage: psf_replay_m7 TRACE OUT (semihosting command line)\n");
        return 2;
    }
    h.in = semi_open(word[1], SEMI_MODE_RB);
    h.out = semi_open(word[2], SEMI_MODE_WB);
    if (h.in < 0 || h.out < 0) {
        semi_puts("psf_replay_m7: cannot open the trace or the output\n");
        return 2;
    }
    size = semi_flen(h.in);
    if (size < 0) {
        semi_puts("psf_replay_m7: cannot size the trace\n");
        return 2;
    }
    io.size = (uint32_t)size;
    io.read = rd;
    io.write = wr;
    io.ctx = &h;
    rc = psf_replay_run(&io);
    (void)semi_close(h.in);
    (void)semi_close(h.out);
    if (rc != 0) {
        semi_puts("psf_replay_m7: replay failed\n");
    }
    return rc;
}
