/* Trace replay through the core, one output record per tick (format in psf_replay.h). Freestanding:
 * no libc, all I/O through the caller's callbacks; built with the core's flags on both machines. The
 * configuration mirrors host/psf_trace_main.c (finger mode: the middle finger's tables and the trace's
 * preload; hand mode: each channel's own tables, CMC enabled at target 100 with counts tick / 10). */
#include "psf_replay.h"

#include <stdbool.h>

#include "psf_fw.h"

#define OUT_BUF 4096u
#define HEADER_BYTES 36u /* magic, version, mode, channels, ticks, 4 x float32 */
#define C_THRESHOLD_WORDS 24u /* the fields read_thresholds reads: the first 24 of psf_thresholds_t */

typedef struct {
    const psf_replay_io_t *io;
    uint8_t buf[OUT_BUF];
    uint32_t n;
    int err;
} out_t;

typedef union {
    float f;
    uint32_t u;
} f32_bits_t;

static void flush(out_t *o)
{
    if (o->n > 0u && o->err == 0) {
        o->err = o->io->write(o->io->ctx, o->buf, o->n) != 0 ? 3 : 0;
    }
    o->n = 0u;
}

static void put_u32(out_t *o, uint32_t v)
{
    if (o->n + 4u > OUT_BUF) {
        flush(o);
    }
    o->buf[o->n] = (uint8_t)(v & 0xFFu);
    o->buf[o->n + 1u] = (uint8_t)((v >> 8) & 0xFFu);
    o->buf[o->n + 2u] = (uint8_t)((v >> 16) & 0xFFu);
    o->buf[o->n + 3u] = (uint8_t)(v >> 24);
    o->n += 4u;
}

static void put_f32(out_t *o, float v)
{
    f32_bits_t b;
    b.f = v;
    put_u32(o, b.u);
}

static void put_i32(out_t *o, int32_t v)
{
    put_u32(o, (uint32_t)v);
}

static int rd_u32(const psf_replay_io_t *io, uint32_t *v)
{
    uint8_t b[4];
    if (io->read(io->ctx, b, 4u) != 0) {
        return -1;
    }
    *v = (uint32_t)b[0] | ((uint32_t)b[1] << 8) | ((uint32_t)b[2] << 16) | ((uint32_t)b[3] << 24);
    return 0;
}

static int rd_i32(const psf_replay_io_t *io, int32_t *v)
{
    uint32_t u;
    if (rd_u32(io, &u) != 0) {
        return -1;
    }
    *v = (int32_t)u;
    return 0;
}

static int rd_f32(const psf_replay_io_t *io, float *v)
{
    f32_bits_t b;
    if (rd_u32(io, &b.u) != 0) {
        return -1;
    }
    *v = b.f;
    return 0;
}

static int read_thresholds(const psf_replay_io_t *io, psf_thresholds_t *th)
{
    int32_t b = 0;
    int e = 0;
    e |= rd_i32(io, &th->window);
    e |= rd_i32(io, &th->type_delay);
    e |= rd_f32(io, &th->r_prox);
    e |= rd_f32(io, &th->r_dist);
    e |= rd_f32(io, &th->s_load);
    e |= rd_f32(io, &th->s_rigid);
    e |= rd_f32(io, &th->s_instab);
    e |= rd_i32(io, &th->slope_window);
    e |= rd_f32(io, &th->slope_min_dx);
    e |= rd_f32(io, &th->rigid_eval_tension);
    e |= rd_f32(io, &th->target_tension);
    e |= rd_i32(io, &b);
    th->halt_on_soft = b != 0;
    e |= rd_f32(io, &th->blank_excursion);
    e |= rd_f32(io, &th->duty_close);
    e |= rd_f32(io, &th->duty_preload);
    e |= rd_f32(io, &th->duty_open);
    e |= rd_i32(io, &th->hold_settle);
    e |= rd_f32(io, &th->dist_extension);
    e |= rd_f32(io, &th->dist_flexion);
    e |= rd_f32(io, &th->support_lost_fraction);
    e |= rd_i32(io, &th->dist_persist);
    e |= rd_i32(io, &th->adc_min_valid);
    e |= rd_i32(io, &th->adc_max_valid);
    e |= rd_i32(io, &th->max_counts_per_tick);
    return e;
}

static void put_est(out_t *o, const psf_est_t *e)
{
    put_f32(o, e->x_pc);
    put_f32(o, e->t_pc);
    put_f32(o, e->x_dc);
    put_f32(o, e->t_dc);
    put_f32(o, e->q1);
    put_f32(o, e->q2);
    put_f32(o, e->k_rel);
    put_f32(o, e->max_local_slope);
    put_i32(o, e->grasp);
    put_i32(o, e->rigid);
    put_f32(o, e->hold_baseline);
    put_f32(o, e->rmse);
    put_f32(o, e->local_slope);
    put_f32(o, e->global_slope);
}

static void put_tick(out_t *o, const psf_tick_out_t *t, bool pause, const psf_est_t *e)
{
    uint32_t j;
    put_f32(o, t->duty);
    put_u32(o, (uint32_t)t->state);
    put_u32(o, t->n_events);
    for (j = 0u; j < t->n_events; ++j) {
        put_u32(o, (uint32_t)t->events[j].tick); /* int32 or uint32 in the core: the same 4 bytes */
        put_u32(o, (uint32_t)t->events[j].event);
    }
    put_u32(o, pause ? 1u : 0u);
    put_est(o, e);
}

typedef __typeof__(((psf_hand_in_t *)0)->tick) core_tick_t;

int psf_replay_run(const psf_replay_io_t *io)
{
    static psf_finger_t finger;
    static psf_hand_t hand;
    static psf_hand_out_t hout;
    static out_t o;
    static psf_hand_in_t in;
    static psf_hand_config_t cfg;
    psf_thresholds_t th;
    psf_tick_out_t fout;
    uint8_t magic[4];
    uint32_t version, mode, channels, ticks, k, c, raw_tick, n_words;
    uint64_t rows;
    int32_t code, counts, cmd, pause;
    float cal_a, cal_b, mpc, preload;

    o.io = io;
    o.n = 0u;
    o.err = 0;
    if (io->read(io->ctx, magic, 4u) != 0 || magic[0] != 'P' || magic[1] != 'S' || magic[2] != 'F' ||
        magic[3] != 'T' || rd_u32(io, &version) || version != 1u || rd_u32(io, &mode) || rd_u32(io, &channels) ||
        rd_u32(io, &ticks) || rd_f32(io, &cal_a) || rd_f32(io, &cal_b) || rd_f32(io, &mpc) ||
        rd_f32(io, &preload) || mode > 1u || channels != (mode == 0u ? 1u : (uint32_t)PSF_N_FINGERS) ||
        ticks > 0x7FFFFFFFu) {
        return 2;
    }
    /* threshold words = what remains after the header and the tick rows */
    rows = (uint64_t)ticks * (4u + 16u * (uint64_t)channels);
    if ((uint64_t)io->size < HEADER_BYTES + rows || (io->size - HEADER_BYTES - (uint32_t)rows) % 4u != 0u) {
        return 2;
    }
    n_words = (io->size - HEADER_BYTES - (uint32_t)rows) / 4u;
    /* fields past the first C_THRESHOLD_WORDS keep the C defaults (the Python defaults, field for field) */
    psf_thresholds_default(&th);
    if (n_words < C_THRESHOLD_WORDS || read_thresholds(io, &th) != 0) {
        return 2;
    }
    for (k = C_THRESHOLD_WORDS; k < n_words; ++k) {
        if (rd_u32(io, &raw_tick) != 0) {
            return 2;
        }
    }
    if (mode == 0u) {
        if (psf_finger_init(&finger, psf_tables_default(), &th, cal_a, cal_b, mpc) != 0) {
            return 2;
        }
        psf_finger_set_preload(&finger, preload);
    } else {
        for (c = 0u; c < (uint32_t)PSF_N_FINGERS; ++c) {
            cfg.tab[c] = psf_tables_channel((int32_t)c);
            cfg.cal_slope[c] = cal_a;
            cfg.cal_intercept[c] = cal_b;
        }
        cfg.th = &th;
        cfg.metres_per_count = mpc;
        cfg.cmc_gain = 0.01f;
        cfg.cmc_max_duty = 1.0f;
        if (psf_hand_init(&hand, &cfg) != 0) {
            return 2;
        }
        for (c = 0u; c < (uint32_t)PSF_N_FINGERS; ++c) {
            psf_finger_set_preload(&hand.finger[c], preload);
        }
        in.cmc_enable = true;
        in.cmc_target = 100;
    }
    put_u32(&o, 0x4F465350u); /* "PSFO" */
    put_u32(&o, 1u);
    put_u32(&o, mode);
    put_u32(&o, channels);
    put_u32(&o, ticks);
    for (k = 0u; k < ticks; ++k) {
        if (rd_u32(io, &raw_tick)) {
            return 2;
        }
        if (mode == 0u) {
            if (rd_i32(io, &code) || rd_i32(io, &counts) || rd_i32(io, &cmd) || rd_i32(io, &pause)) {
                return 2;
            }
            psf_finger_step(&finger, code, counts, (core_tick_t)raw_tick, (psf_command_t)cmd, pause != 0, &fout);
            put_tick(&o, &fout, pause != 0, &finger.est);
        } else {
            in.tick = (core_tick_t)raw_tick;
            for (c = 0u; c < (uint32_t)PSF_N_FINGERS; ++c) {
                if (rd_i32(io, &code) || rd_i32(io, &counts) || rd_i32(io, &cmd) || rd_i32(io, &pause)) {
                    return 2;
                }
                in.code[c] = code;
                in.counts[c] = counts;
                in.command[c] = (psf_command_t)cmd;
            }
            in.cmc_counts = (int32_t)(k / 10u);
            psf_hand_step(&hand, &in, &hout);
            for (c = 0u; c < (uint32_t)PSF_N_FINGERS; ++c) {
                put_tick(&o, &hout.finger[c], hout.pause[c], &hout.est[c]);
            }
            put_f32(&o, hout.cmc_duty);
        }
        if (o.err != 0) {
            return o.err;
        }
    }
    flush(&o);
    return o.err;
}
