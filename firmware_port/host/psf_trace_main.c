/* Host-only trace driver (never on the target): replays a recorded trace file through the core and
 * prints every event and the final states/estimates. Built with -fsanitize=address,undefined by the
 * test suite and run under callgrind by experiments/firmware_cost.py.
 *
 * Trace file (little endian, written by firmware_port/trace_io.py):
 *   "PSFT", int32 version=1, int32 mode (0 = one finger with the recorded pause input, 1 = hand),
 *   int32 channels (1 or 5), int32 ticks, float32 cal_slope, cal_intercept, metres_per_count, preload,
 *   34 x 4 bytes of thresholds in psf_thresholds_t field order (int32 or float32; bool as int32),
 *   then per tick: uint32 tick (the same 4 bytes as the int32 numpy writes below 2^31), channels x (int32 code, int32 counts, int32 command, int32 pause).
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "psf_fw.h"

static int rd_i32(FILE *fp, int32_t *v)
{
    return fread(v, sizeof *v, 1u, fp) == 1u ? 0 : -1;
}

static int rd_u32(FILE *fp, uint32_t *v)
{
    return fread(v, sizeof *v, 1u, fp) == 1u ? 0 : -1;
}

static int rd_f32(FILE *fp, float *v)
{
    return fread(v, sizeof *v, 1u, fp) == 1u ? 0 : -1;
}

static int read_thresholds(FILE *fp, psf_thresholds_t *th)
{
    int32_t b = 0;
    int e = 0;
    e |= rd_i32(fp, &th->window);
    e |= rd_i32(fp, &th->type_delay);
    e |= rd_f32(fp, &th->r_prox);
    e |= rd_f32(fp, &th->r_dist);
    e |= rd_f32(fp, &th->s_load);
    e |= rd_f32(fp, &th->s_rigid);
    e |= rd_f32(fp, &th->s_instab);
    e |= rd_i32(fp, &th->slope_window);
    e |= rd_f32(fp, &th->slope_min_dx);
    e |= rd_f32(fp, &th->rigid_eval_tension);
    e |= rd_f32(fp, &th->target_tension);
    e |= rd_i32(fp, &b);
    th->halt_on_soft = b != 0;
    e |= rd_f32(fp, &th->blank_excursion);
    e |= rd_f32(fp, &th->duty_close);
    e |= rd_f32(fp, &th->duty_preload);
    e |= rd_f32(fp, &th->duty_open);
    e |= rd_i32(fp, &th->hold_settle);
    e |= rd_f32(fp, &th->dist_extension);
    e |= rd_f32(fp, &th->dist_flexion);
    e |= rd_f32(fp, &th->support_lost_fraction);
    e |= rd_i32(fp, &th->dist_persist);
    e |= rd_i32(fp, &th->adc_min_valid);
    e |= rd_i32(fp, &th->adc_max_valid);
    e |= rd_i32(fp, &th->max_counts_per_tick);
    /* the driving phases' supervision (issue 12), appended to psf_thresholds_t */
    e |= rd_i32(fp, &th->adc_fail_code);
    e |= rd_f32(fp, &th->stall_duty);
    e |= rd_i32(fp, &th->stall_ticks);
    e |= rd_f32(fp, &th->slack_tension);
    e |= rd_f32(fp, &th->slack_excursion);
    e |= rd_i32(fp, &th->stuck_counts);
    e |= rd_i32(fp, &th->timeout_flexion);
    e |= rd_i32(fp, &th->timeout_loading);
    e |= rd_i32(fp, &th->timeout_preload);
    e |= rd_i32(fp, &th->timeout_release);
    return e;
}

static void print_est(int ch, const psf_est_t *e)
{
    printf("X %d %a %a %a %a %a %a %a %a %d %d %a %a %a %a\n", ch, (double)e->x_pc, (double)e->t_pc,
           (double)e->x_dc, (double)e->t_dc, (double)e->q1, (double)e->q2, (double)e->k_rel,
           (double)e->max_local_slope, (int)e->grasp, (int)e->rigid, (double)e->hold_baseline, (double)e->rmse,
           (double)e->local_slope, (double)e->global_slope);
}

int main(int argc, char **argv)
{
    FILE *fp;
    char magic[4];
    int32_t version, mode, channels, ticks, k, c;
    float cal_a, cal_b, mpc, preload;
    psf_thresholds_t th;
    static psf_finger_t finger;
    static psf_hand_t hand;
    static psf_hand_out_t hout;
    psf_hand_in_t in;
    psf_tick_out_t fout;
    psf_hand_config_t cfg;
    unsigned long n_events = 0ul;

    if (argc != 2) {
        fprintf(stderr, "usage: %s TRACE\n", argv[0]);
        return 2;
    }
    fp = fopen(argv[1], "rb");
    if (fp == NULL) {
        perror(argv[1]);
        return 2;
    }
    if (fread(magic, 1u, 4u, fp) != 4u || memcmp(magic, "PSFT", 4u) != 0 || rd_i32(fp, &version) ||
        version != 1 || rd_i32(fp, &mode) || rd_i32(fp, &channels) || rd_i32(fp, &ticks) ||
        rd_f32(fp, &cal_a) || rd_f32(fp, &cal_b) || rd_f32(fp, &mpc) || rd_f32(fp, &preload) ||
        read_thresholds(fp, &th) || (mode == 0 && channels != 1) || (mode == 1 && channels != PSF_N_FINGERS) ||
        (mode != 0 && mode != 1) || ticks < 0) {
        fprintf(stderr, "%s: not a PSF trace\n", argv[1]);
        return 2;
    }
    if (mode == 0) {
        if (psf_finger_init(&finger, psf_tables_default(), &th, cal_a, cal_b, mpc) != 0) {
            fprintf(stderr, "thresholds do not fit the buffers\n");
            return 2;
        }
        psf_finger_set_preload(&finger, preload);
    } else {
        for (c = 0; c < PSF_N_FINGERS; ++c) {
            cfg.tab[c] = psf_tables_channel(c); /* the hand: each channel's own tables, as the board */
            cfg.cal_slope[c] = cal_a;
            cfg.cal_intercept[c] = cal_b;
        }
        cfg.th = &th;
        cfg.metres_per_count = mpc;
        cfg.cmc_gain = 0.01f;
        cfg.cmc_max_duty = 1.0f;
        if (psf_hand_init(&hand, &cfg) != 0) {
            fprintf(stderr, "thresholds do not fit the buffers\n");
            return 2;
        }
        for (c = 0; c < PSF_N_FINGERS; ++c) {
            psf_finger_set_preload(&hand.finger[c], preload);
        }
        in.cmc_enable = true;
        in.cmc_target = 100;
    }
    for (k = 0; k < ticks; ++k) {
        int32_t code, counts, cmd, pause;
        uint32_t tick, j;
        if (rd_u32(fp, &tick)) {
            fprintf(stderr, "trace truncated at tick %d\n", (int)k);
            return 2;
        }
        if (mode == 0) {
            if (rd_i32(fp, &code) || rd_i32(fp, &counts) || rd_i32(fp, &cmd) || rd_i32(fp, &pause)) {
                return 2;
            }
            psf_finger_step(&finger, code, counts, tick, (psf_command_t)cmd, pause != 0, &fout);
            for (j = 0u; j < fout.n_events; ++j) {
                printf("E 0 %lu %d\n", (unsigned long)fout.events[j].tick, (int)fout.events[j].event);
            }
            n_events += fout.n_events;
        } else {
            in.tick = tick;
            for (c = 0; c < PSF_N_FINGERS; ++c) {
                if (rd_i32(fp, &code) || rd_i32(fp, &counts) || rd_i32(fp, &cmd) || rd_i32(fp, &pause)) {
                    return 2;
                }
                in.code[c] = code;
                in.counts[c] = counts;
                in.command[c] = (psf_command_t)cmd;
            }
            in.cmc_counts = k / 10;
            psf_hand_step(&hand, &in, &hout);
            for (c = 0; c < PSF_N_FINGERS; ++c) {
                for (j = 0u; j < hout.finger[c].n_events; ++j) {
                    printf("E %d %lu %d\n", (int)c, (unsigned long)hout.finger[c].events[j].tick,
                           (int)hout.finger[c].events[j].event);
                }
                n_events += hout.finger[c].n_events;
            }
        }
    }
    fclose(fp);
    if (mode == 0) {
        printf("S 0 %d\n", (int)finger.state);
        print_est(0, &finger.est);
    } else {
        for (c = 0; c < PSF_N_FINGERS; ++c) {
            printf("S %d %d\n", (int)c, (int)hand.finger[c].state);
            print_est((int)c, &hand.finger[c].est);
        }
    }
    printf("T %d %lu\n", (int)ticks, n_events);
    return 0;
}
