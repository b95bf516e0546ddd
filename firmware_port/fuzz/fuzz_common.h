/* Shared parts of the libFuzzer harnesses (fuzz_finger.c, fuzz_hand.c): a byte reader, the threshold
 * presets, the plant that closes the loop (so that the fuzzer reaches contact, loading and holding, not only
 * noise), and the per-finger invariants. Host-only, built by `make -C firmware_port fuzz` with
 * clang -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all: any UB (signed overflow, an
 * out-of-range float to int conversion, an out-of-bounds index) aborts the run as a crash. */
#ifndef PSF_FUZZ_COMMON_H
#define PSF_FUZZ_COMMON_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "psf_fw.h"

typedef struct {
    const uint8_t *p;
    size_t n;
} fz_reader_t;

/* the next k bytes, big end first; 0 once the input is spent */
static uint32_t fz_take(fz_reader_t *r, unsigned k)
{
    uint32_t v = 0u;
    unsigned i;
    for (i = 0u; i < k; ++i) {
        v = (v << 8) | (r->n > 0u ? (uint32_t)*r->p : 0u);
        if (r->n > 0u) {
            r->p++;
            r->n--;
        }
    }
    return v;
}

static float fz_bits_to_float(uint32_t u)
{
    union {
        uint32_t u;
        float f;
    } c;
    c.u = u;
    return c.f;
}

static int fz_finite(float x)
{
    return (x - x) == 0.0f;
}

#define FZ_CHECK(cond, what)                                                                                   \
    do {                                                                                                      \
        if (!(cond)) {                                                                                        \
            fprintf(stderr, "invariant violated: %s (%s:%d)\n", what, __FILE__, __LINE__);                    \
            abort();                                                                                          \
        }                                                                                                     \
    } while (0)

/* The thresholds a run uses: a preset (defaults, Table III's, the smallest windows, the largest windows),
 * then optionally one field overwritten with raw fuzzer bits: the init check must refuse what the core cannot
 * run, and whatever it accepts must run clean. */
static void fz_thresholds(fz_reader_t *r, psf_thresholds_t *th)
{
    const uint32_t preset = fz_take(r, 1);
    const uint32_t field = fz_take(r, 1);
    const uint32_t raw = fz_take(r, 4);
    psf_thresholds_default(th);
    switch (preset & 3u) {
    case 1u:
        th->halt_on_soft = false;
        break;
    case 2u:
        th->window = 2;
        th->type_delay = 1;
        th->slope_window = 1;
        th->hold_settle = 0;
        th->dist_persist = 1;
        break;
    case 3u:
        th->window = PSF_RING_R;
        th->slope_window = PSF_RING - 1;
        break;
    default:
        break;
    }
    if ((preset & 0x80u) != 0u) {
        /* one field with raw bits: the struct's 4-byte fields in order (bool halt_on_soft from the low bit) */
        int32_t *const ints[] = {&th->window, &th->type_delay, &th->slope_window, &th->hold_settle,
                                 &th->dist_persist, &th->adc_min_valid, &th->adc_max_valid,
                                 &th->max_counts_per_tick};
        float *const floats[] = {&th->r_prox, &th->r_dist, &th->s_load, &th->s_rigid, &th->s_instab,
                                 &th->slope_min_dx, &th->rigid_eval_tension, &th->target_tension,
                                 &th->blank_excursion, &th->duty_close, &th->duty_preload, &th->duty_open,
                                 &th->dist_extension, &th->dist_flexion, &th->support_lost_fraction};
        const uint32_t n_int = (uint32_t)(sizeof ints / sizeof ints[0]);
        const uint32_t n_float = (uint32_t)(sizeof floats / sizeof floats[0]);
        const uint32_t k = field % (n_int + n_float + 1u);
        if (k < n_int) {
            *ints[k] = (int32_t)raw;
        } else if (k < n_int + n_float) {
            *floats[k - n_int] = fz_bits_to_float(raw);
        } else {
            th->halt_on_soft = (raw & 1u) != 0u;
        }
    }
}

/* One channel of the plant: the spool follows the duty (5 counts per tick at full duty, plus the fuzzer's
 * noise); past the contact excursion the tension code rises by `stiff` codes per count. */
typedef struct {
    int32_t pos;
    int32_t contact;
    int32_t stiff;
} fz_plant_t;

static int32_t fz_plant_step(fz_plant_t *pl, float duty, int32_t noise)
{
    int32_t over;
    pl->pos += (int32_t)(duty * 5.0f) + noise;
    /* the spool's end stops (a free finger flexes on without an object): clamped, never a jump */
    pl->pos = pl->pos < -100000 ? -100000 : (pl->pos > 100000 ? 100000 : pl->pos);
    over = pl->pos - pl->contact;
    /* free flexion rises one code per 64 counts (0.23 N/mm at 0.066 N/code, inside the free reference's
     * 0.14-1 N/mm): a code that stays put while the spool turns is the supervision's stuck ADC (issue 12) */
    return 50 + pl->pos / 64 + (over > 0 ? over * pl->stiff : 0);
}

/* A code the fuzzer wants extreme: the ADC range's edges and values far outside it. */
static int32_t fz_extreme_code(uint32_t k)
{
    static const int32_t v[8] = {0, 1, 2046, 2047, 4095, -1, INT32_MIN, INT32_MAX};
    return v[k & 7u];
}

/* What every tick's output must satisfy, in any state, for any input. */
static void fz_check_finger(const psf_finger_t *f, const psf_tick_out_t *o, uint32_t tick)
{
    const psf_thresholds_t *th = f->th;
    uint32_t k;
    FZ_CHECK(o->state >= PSF_IDLE && o->state <= PSF_RELEASE, "state in range");
    FZ_CHECK(o->state == f->state, "reported state is the machine's");
    FZ_CHECK(fz_finite(o->duty) && o->duty >= -1.0f && o->duty <= 1.0f, "duty finite in [-1, 1]");
    FZ_CHECK(o->duty == 0.0f || o->duty == th->duty_close || o->duty == th->duty_preload || o->duty == th->duty_open,
             "duty is one of the configured duties");
    if (o->state == PSF_IDLE || o->state == PSF_FAULT || o->state == PSF_PAUSED || o->state == PSF_HOLD ||
        o->state == PSF_HALTED_SOFT || o->state == PSF_HALTED_UNSTABLE) {
        FZ_CHECK(o->duty == 0.0f, "motor off in IDLE, FAULT, PAUSED, HOLD and the halts");
    }
    FZ_CHECK(o->n_events <= 4u && o->n_events <= PSF_MAX_EVENTS, "at most 4 events in a tick");
    for (k = 0u; k < o->n_events; ++k) {
        FZ_CHECK(o->events[k].event != PSF_EV_NONE && (int)o->events[k].event < 64, "event code");
        /* an event carries this tick, or its onset: a distal contact window/2 back, a disturbance dist_persist-1
         * back, or the contact sample of the crossing being typed (any time back: CONTACT_CHECK can be paused) */
        const uint32_t t = o->events[k].tick;
        FZ_CHECK(t == tick || t == tick - (uint32_t)(th->window / 2) || t == tick - (uint32_t)(th->dist_persist - 1) ||
                     t == f->contact_tick,
                 "event tick is this tick or its onset's");
    }
    FZ_CHECK(f->est.grasp >= 0 && f->est.grasp <= 2, "grasp estimate");
    FZ_CHECK(f->est.rigid >= -1 && f->est.rigid <= 1, "rigid estimate");
    FZ_CHECK(f->n >= 0 && f->head >= -1 && f->head < PSF_RING, "ring indices");
}

#endif
