/* Host side of the QEMU parity check: psf_replay.c over stdio (usage: psf_replay TRACE OUT). */
#include <stdio.h>

#include "psf_replay.h"

typedef struct {
    FILE *in;
    FILE *out;
} files_t;

static int rd(void *ctx, uint8_t *buf, uint32_t n)
{
    return fread(buf, 1u, n, ((files_t *)ctx)->in) == n ? 0 : -1;
}

static int wr(void *ctx, const uint8_t *buf, uint32_t n)
{
    return fwrite(buf, 1u, n, ((files_t *)ctx)->out) == n ? 0 : -1;
}

int main(int argc, char **argv)
{
    files_t f;
    psf_replay_io_t io;
    long size;
    int rc;
    if (argc != 3) {
        fprintf(stderr, "usage: %s TRACE OUT\n", argv[0]);
        return 2;
    }
    f.in = fopen(argv[1], "rb");
    f.out = fopen(argv[2], "wb");
    if (f.in == NULL || f.out == NULL) {
        perror("psf_replay");
        return 2;
    }
    if (fseek(f.in, 0L, SEEK_END) != 0 || (size = ftell(f.in)) < 0 || fseek(f.in, 0L, SEEK_SET) != 0) {
        perror(argv[1]);
        return 2;
    }
    io.size = (uint32_t)size;
    io.read = rd;
    io.write = wr;
    io.ctx = &f;
    rc = psf_replay_run(&io);
    fclose(f.in);
    if (fclose(f.out) != 0 && rc == 0) {
        rc = 3;
    }
    if (rc != 0) {
        fprintf(stderr, "%s: replay failed (%d)\n", argv[1], rc);
    }
    return rc;
}
