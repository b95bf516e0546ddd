/* Teensy 4.1 wiring of the hand core: compiled in the target build (make target) and linked into the board
 * image (make image), never run on the host. Uses only psf_hal.h and the core.
 * The hand's state is a function-local static so that the linker places it in .bss (DTCM), where the RAM
 * budget sees it; the core itself holds no state outside the psf_hand_t it is given.
 * Parity with the numpy golden model needs the FPU at its reset configuration (FPSCR: round to nearest,
 * FZ = 0 so subnormals are kept, DN = 0): the startup code does not change it and psf_hal_init refuses to
 * run the core when it is not so. The compiler's VMLA.F32 is ARM's chained (not fused) multiply-accumulate,
 * rounded after the multiply, so it gives the same bits as a separate multiply and add; -ffp-contract=off
 * keeps the fused VFMA out.
 *
 * Fail-safe rules:
 *   - board or core configuration refused at init: every output off, never driven; the tick loop keeps
 *     running only to report INIT_FAULT to the host and to feed the watchdog. Feeding it is deliberate:
 *     a watchdog reset would rerun the same init on the same configuration and fail again, a reset loop
 *     that re-drives the pins at every boot and hides the cause from the host;
 *   - no valid host frame for PSF_LINK_TIMEOUT_TICKS (100 ms, psf_frame.h): every output off while the
 *     link is down, and on the tick it goes down every finger gets STOP (grasp mode: the hand STOP), so
 *     that the core does not resume a half-done grasp when frames come back;
 *   - a tick overrun: skipped by the HAL, seen by the core as a tick gap (FAULT_TICK_GAP, motor off).
 * The tick is a uint32 counter that wraps after 49.7 days; the core's tick type is taken from its own
 * struct (GNU __typeof__) so this file follows the core's int32 -> uint32 change without a cast that
 * would hide a narrowing. */
#include "psf_fw.h"
#include "psf_hal.h"

static const psf_thresholds_t THRESHOLDS = PSF_THRESHOLDS_DEFAULTS;

typedef __typeof__(((psf_hand_in_t *)0)->tick) core_tick_t;

static void outputs_off_forever(void)
{
    uint32_t now;
    psf_hal_outputs_off();
    psf_hal_watchdog_start();
    for (;;) {
        now = psf_hal_wait_tick();
        psf_hal_outputs_off();
        (void)psf_hal_link_poll(now);
        psf_hal_report_init_fault(now);
        psf_hal_tick_done();
    }
}

int main(void)
{
    static psf_hand_t hand;
    /* one output record for both modes (the per-finger layer's output is gout.hand): RAM is 8 KB */
    static psf_grasp_out_t gout;
    psf_hand_out_t *const out = &gout.hand;
    psf_hand_config_t cfg;
    psf_hand_in_t in;
    psf_grasp_in_t gin;
    psf_hand_command_t hcmd = PSF_HCMD_NONE;
    uint32_t ch;
    uint32_t now;
    int32_t target = 0;
    bool live;
    bool was_live = false;

    if (psf_hal_init() != 0) {
        outputs_off_forever();
    }
    for (ch = 0u; ch < (uint32_t)PSF_N_FINGERS; ++ch) {
        cfg.tab[ch] = psf_tables_channel((int32_t)ch); /* each channel's own generated tables */
        psf_hal_calibration(ch, &cfg.cal_slope[ch], &cfg.cal_intercept[ch]);
    }
    cfg.th = &THRESHOLDS;
    cfg.metres_per_count = psf_hal_metres_per_count();
    cfg.cmc_gain = 0.01f;
    cfg.cmc_max_duty = 1.0f;
    if (psf_hand_init(&hand, &cfg) != 0) {
        outputs_off_forever(); /* the configuration does not validate: never drive a motor */
    }
    psf_hal_watchdog_start();
    for (;;) {
        now = psf_hal_wait_tick();
        live = psf_hal_link_poll(now);
        const bool dropped = was_live && !live;
        was_live = live;
        if (psf_hal_hand_command(&hcmd)) {
            /* grasp mode: the grasp layer issues the per-finger commands and the CMC target itself
             * (opposition, contact-pause, loading, lift flag); use one mode for a whole run */
            gin.tick = (core_tick_t)now;
            for (ch = 0u; ch < (uint32_t)PSF_N_FINGERS; ++ch) {
                gin.code[ch] = psf_hal_read_adc(ch);
                gin.counts[ch] = psf_hal_read_encoder(ch);
            }
            gin.cmc_counts = psf_hal_read_encoder(PSF_HAL_CMC_CHANNEL);
            gin.command = dropped ? PSF_HCMD_STOP : hcmd;
            psf_hand_grasp_step(&hand, &gin, &gout);
            if (live) {
                for (ch = 0u; ch < (uint32_t)PSF_N_FINGERS; ++ch) {
                    psf_hal_write_pwm(ch, gout.hand.finger[ch].duty);
                }
                psf_hal_write_pwm(PSF_HAL_CMC_CHANNEL, gout.hand.cmc_duty);
            } else {
                psf_hal_outputs_off();
            }
            psf_hal_report_grasp(now, &gout);
            psf_hal_tick_done();
            continue;
        }
        in.tick = (core_tick_t)now;
        for (ch = 0u; ch < (uint32_t)PSF_N_FINGERS; ++ch) {
            in.code[ch] = psf_hal_read_adc(ch);
            in.counts[ch] = psf_hal_read_encoder(ch);
            in.command[ch] = dropped ? PSF_CMD_STOP : psf_hal_host_command(ch);
        }
        in.cmc_counts = psf_hal_read_encoder(PSF_HAL_CMC_CHANNEL);
        in.cmc_enable = psf_hal_cmc_target(&target);
        in.cmc_target = target;
        psf_hand_step(&hand, &in, out);
        if (live) {
            for (ch = 0u; ch < (uint32_t)PSF_N_FINGERS; ++ch) {
                psf_hal_write_pwm(ch, out->finger[ch].duty);
            }
            psf_hal_write_pwm(PSF_HAL_CMC_CHANNEL, out->cmc_duty);
        } else {
            psf_hal_outputs_off();
        }
        psf_hal_report(now, out);
        psf_hal_tick_done();
    }
}
