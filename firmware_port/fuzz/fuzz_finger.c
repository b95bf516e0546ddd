/* libFuzzer harness of one PSF finger (psf_finger_init + psf_finger_step), issue 12 item 4.
 *
 * Input: a 14-byte header (thresholds preset and one raw field, calibration, start tick, preload, plant),
 * then 4 bytes per tick until the input ends: b2 and b3 are the ADC and encoder noise (int8 / 64, +-2); b0 ==
 * 0xFF makes the tick an odd one, by b1 % 8: a command (b1 / 8 % 5), an extreme ADC code, a tick step of
 * (int8)b2 (gap, repeat, backwards) instead of +1, an encoder jump of (int8)b2 * 64, a pause toggle. Odd ticks
 * are rare in random bytes, so that the closed loop gets through contact, loading and holding between them.
 * The start tick is the header's, or (header bit) within 4096 ticks of UINT32_MAX so that runs cross the wrap.
 * Invariants (fuzz_common.h fz_check_finger): state in range, duty finite, in [-1, 1], one of the configured
 * duties and 0 in IDLE/FAULT/PAUSED/HOLD/halts, events bounded and at their ticks; a config the init refuses
 * leaves the finger untouched. */
#include <string.h>

#include "fuzz_common.h"

static unsigned long long g_inputs, g_ticks, g_refused, g_state[PSF_RELEASE + 1];

static void report(void)
{
    int s;
    fprintf(stderr, "fuzz_finger: %llu inputs, %llu ticks, %llu configs refused; ticks per state:", g_inputs, g_ticks,
            g_refused);
    for (s = 0; s <= PSF_RELEASE; ++s) {
        fprintf(stderr, " %llu", g_state[s]);
    }
    fprintf(stderr, "\n");
}

int LLVMFuzzerInitialize(int *argc, char ***argv);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc;
    (void)argv;
    atexit(report);
    return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static psf_finger_t f, before;
    static psf_thresholds_t th;
    fz_reader_t r = {data, size};
    psf_tick_out_t out;
    fz_plant_t plant;
    uint32_t tick, flags;
    float cal_a, cal_b;
    int rc;
    bool pause = false, first = true;

    g_inputs++;
    fz_thresholds(&r, &th);
    flags = fz_take(&r, 1);
    cal_a = (flags & 1u) != 0u ? fz_bits_to_float(fz_take(&r, 4)) : 0.066f; /* eq. (3) [N/code] */
    cal_b = -1.0f;
    tick = fz_take(&r, 4);
    if ((flags & 2u) != 0u) {
        tick = UINT32_MAX - (tick & 0xFFFu);
    }
    plant.pos = 0;
    plant.contact = (int32_t)(fz_take(&r, 1) * 16u) + 800; /* 3.6-22 mm at 4.5 um/count */
    plant.stiff = (int32_t)(fz_take(&r, 1) % 8u);          /* 0 (no object) .. 7 codes per count */

    memset(&f, 0xA5, sizeof f); /* any bytes: a refused init must leave them as they were */
    before = f;
    rc = psf_finger_init(&f, psf_tables_default(), &th, cal_a, cal_b, 4.5e-6f);
    if (rc != PSF_CFG_OK) {
        FZ_CHECK(rc < 0 && memcmp(&f, &before, sizeof f) == 0, "a refused config leaves the finger untouched");
        g_refused++;
        return 0;
    }
    psf_finger_set_preload(&f, (float)(flags >> 4) * 2.5f);
    out.duty = 0.0f;
    while (r.n > 0u) {
        const uint32_t b0 = fz_take(&r, 1), b1 = fz_take(&r, 1), b2 = fz_take(&r, 1), b3 = fz_take(&r, 1);
        const uint32_t odd = b0 == 0xFFu ? b1 % 8u : 8u; /* 8: an ordinary tick */
        psf_command_t cmd = odd == 0u ? (psf_command_t)(b1 / 8u % 5u) : PSF_CMD_NONE;
        uint32_t step = 1u;
        int32_t code = fz_plant_step(&plant, out.duty, (int32_t)(int8_t)b3 / 64) + (int32_t)(int8_t)b2 / 64;
        if (first && (flags & 4u) == 0u) {
            cmd = PSF_CMD_START; /* most runs grasp from their first tick */
        }
        first = false;
        if (odd == 1u) {
            code = fz_extreme_code(b2);
        } else if (odd == 2u) {
            step = (uint32_t)(int32_t)(int8_t)b2; /* modular: a wrap is the point, a gap must fault */
        } else if (odd == 3u) {
            plant.pos += (int32_t)(int8_t)b2 * 64;
        } else if (odd == 4u) {
            pause = !pause;
        }
        psf_finger_step(&f, code, plant.pos, tick, cmd, pause, &out);
        fz_check_finger(&f, &out, tick);
        g_ticks++;
        g_state[out.state]++;
        tick += step;
    }
    return 0;
}
