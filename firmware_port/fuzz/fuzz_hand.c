/* libFuzzer harness of the whole hand: five PSF channels under the grasp layer (psf_hand_init,
 * psf_hand_set_grasp_config, psf_hand_grasp_step), issue 12 item 4.
 *
 * Input: the thresholds header of fuzz_common.h, a grasp-config byte (short timeouts so that every phase
 * comes round), the start tick (or near UINT32_MAX), then 8 bytes per tick: b3..b7 per-channel noise (low
 * nibble ADC, high nibble encoder, +-1 each); b0 == 0xFF makes the tick an odd one, by b1 % 4: a host command
 * (b2 % 6), an extreme ADC code (b2) on channel b1 / 4 % 5, a tick step of (int8)b2, an encoder jump on channel
 * b1 / 4 % 5. The host grasps on the first tick (GRASP_POWER or GRASP_TRIPOD by the header) and confirms the
 * lift (LIFTED) when the layer asks for it, as HandGrasp's host does; the CMC follows its duty.
 * Invariants: each finger's (fz_check_finger), the CMC duty finite, within cmc_max_duty and 0 when off, the
 * phase in range, lift exactly in READY/HOLDING, at most 9 hand events in a tick, hand events at this tick. */
#include "fuzz_common.h"

#ifndef PSF_N_PHASES
#define PSF_N_PHASES (PSF_PHASE_RELEASE + 1) /* psf_fw.h names the count once a phase follows RELEASE */
#endif

static unsigned long long g_inputs, g_ticks, g_refused, g_phase[PSF_N_PHASES];

static void report(void)
{
    int p;
    fprintf(stderr, "fuzz_hand: %llu inputs, %llu ticks, %llu configs refused; ticks per phase:", g_inputs, g_ticks,
            g_refused);
    for (p = 0; p < PSF_N_PHASES; ++p) {
        fprintf(stderr, " %llu", g_phase[p]);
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
    static psf_hand_t h;
    static psf_thresholds_t th;
    static psf_grasp_out_t out;
    fz_reader_t r = {data, size};
    psf_hand_config_t cfg;
    psf_grasp_config_t g;
    psf_grasp_in_t in;
    fz_plant_t plant[PSF_N_FINGERS];
    float cmc = 0.0f;
    uint32_t tick, gb, k;
    int32_t i;
    bool first = true;

    g_inputs++;
    fz_thresholds(&r, &th);
    for (i = 0; i < PSF_N_FINGERS; ++i) {
        cfg.tab[i] = psf_tables_channel(i);
        cfg.cal_slope[i] = 0.066f;
        cfg.cal_intercept[i] = -1.0f;
        plant[i].pos = 0;
        plant[i].contact = 1000 + 100 * i; /* past the 4 mm blank excursion (889 counts) */
        plant[i].stiff = 1 + i % 3;
    }
    cfg.th = &th;
    cfg.metres_per_count = 4.5e-6f;
    cfg.cmc_gain = 0.01f;
    cfg.cmc_max_duty = 1.0f;
    if (psf_hand_init(&h, &cfg) != PSF_CFG_OK) {
        g_refused++;
        return 0;
    }
    gb = fz_take(&r, 1);
    psf_grasp_config_default(&g);
    if ((gb & 1u) != 0u) {
        g.oppose_timeout = 400 + (int32_t)(gb >> 1); /* the CMC's way to 95 deg: ~100 ticks */
        g.close_timeout = 500 + (int32_t)gb; /* the fingers reach their contacts in 200-300 ticks */
        g.load_timeout = 300 + (int32_t)gb;
        g.release_timeout = 60 + (int32_t)(gb >> 2);
        g.cmc_tolerance = 300;
        g.cmc_dwell = 3;
    }
    FZ_CHECK(psf_hand_set_grasp_config(&h, &g) == PSF_CFG_OK, "a valid grasp config is accepted");
    tick = fz_take(&r, 4);
    if ((gb & 0x80u) != 0u) {
        tick = UINT32_MAX - (tick & 0xFFFu);
    }
    for (i = 0; i < PSF_N_FINGERS; ++i) {
        out.hand.finger[i].duty = 0.0f;
    }
    out.hand.cmc_duty = 0.0f;
    while (r.n > 0u) {
        const uint32_t b0 = fz_take(&r, 1), b1 = fz_take(&r, 1), b2 = fz_take(&r, 1);
        const uint32_t odd = b0 == 0xFFu ? b1 % 4u : 4u; /* 4: an ordinary tick */
        const uint32_t ch = b1 / 4u % 5u;
        uint32_t step = 1u;
        in.tick = tick;
        for (i = 0; i < PSF_N_FINGERS; ++i) {
            const uint32_t nz = fz_take(&r, 1);
            in.code[i] = fz_plant_step(&plant[i], out.hand.finger[i].duty, (int32_t)(nz >> 4) % 3 - 1) +
                         (int32_t)(nz & 15u) % 3 - 1;
        }
        in.command = PSF_HCMD_NONE;
        if (first) {
            in.command = (gb & 2u) != 0u ? PSF_HCMD_GRASP_TRIPOD : PSF_HCMD_GRASP_POWER;
        } else if (out.lift && out.phase == PSF_PHASE_READY && (b2 & 1u) != 0u) {
            in.command = PSF_HCMD_LIFTED;
        }
        first = false;
        if (odd == 0u) {
            in.command = (psf_hand_command_t)(b2 % 6u);
        } else if (odd == 1u) {
            in.code[ch] = fz_extreme_code(b2);
        } else if (odd == 2u) {
            step = (uint32_t)(int32_t)(int8_t)b2;
        } else if (odd == 3u) {
            plant[ch].pos += (int32_t)(int8_t)b2 * 64;
        }
        for (i = 0; i < PSF_N_FINGERS; ++i) {
            in.counts[i] = plant[i].pos;
        }
        cmc += out.hand.cmc_duty * 20.0f; /* the CMC's worm: ~20 counts per tick at full duty */
        in.cmc_counts = (int32_t)cmc;
        psf_hand_grasp_step(&h, &in, &out);
        g_ticks++;
        g_phase[out.phase]++;
        for (i = 0; i < PSF_N_FINGERS; ++i) {
            fz_check_finger(&h.finger[i], &out.hand.finger[i], tick);
        }
        FZ_CHECK(out.phase >= PSF_PHASE_IDLE && (int)out.phase < PSF_N_PHASES, "phase in range");
        FZ_CHECK(out.phase == h.grasp.phase, "reported phase is the layer's");
        FZ_CHECK(out.lift == (out.phase == PSF_PHASE_READY || out.phase == PSF_PHASE_HOLDING), "lift in READY/HOLDING");
        FZ_CHECK(fz_finite(out.hand.cmc_duty) && out.hand.cmc_duty >= -1.0f && out.hand.cmc_duty <= 1.0f,
                 "CMC duty finite within its saturation");
        FZ_CHECK(out.cmc_enable || out.hand.cmc_duty == 0.0f, "CMC off when disabled (IDLE at the tick's start)");
        FZ_CHECK(out.n_events <= 9u, "at most 9 hand events in a tick");
        for (k = 0u; k < out.n_events; ++k) {
            FZ_CHECK(out.events[k].tick == tick && out.events[k].event != PSF_HEV_NONE, "hand events at this tick");
        }
        tick += step;
        if (cmc < -1.0e6f || cmc > 1.0e6f) {
            cmc = 0.0f;
        }
    }
    return 0;
}
