/* Teensy 4.1 wiring of the hand core: compiled in the target build (make target), never run on the host.
 * The hand's state is a function-local static so that the linker places it in .bss, where the RAM
 * budget sees it; the core itself holds no state outside the psf_hand_t it is given.
 * Parity with the numpy golden model needs the FPU at its reset configuration (FPSCR: round to nearest,
 * FZ = 0 so subnormals are kept, DN = 0): the startup code must not enable flush-to-zero. The compiler's
 * VMLA.F32 is ARM's chained (not fused) multiply-accumulate, rounded after the multiply, so it gives
 * the same bits as a separate multiply and add; -ffp-contract=off keeps the fused VFMA out. */
#include "psf_fw.h"
#include "psf_hal.h"

static const psf_thresholds_t THRESHOLDS = PSF_THRESHOLDS_DEFAULTS;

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
    int32_t target = 0;

    for (ch = 0u; ch < (uint32_t)PSF_N_FINGERS; ++ch) {
        cfg.tab[ch] = psf_tables_channel((int32_t)ch); /* each channel's own generated tables */
        psf_hal_calibration(ch, &cfg.cal_slope[ch], &cfg.cal_intercept[ch]);
    }
    cfg.th = &THRESHOLDS;
    cfg.metres_per_count = psf_hal_metres_per_count();
    cfg.cmc_gain = 0.01f;
    cfg.cmc_max_duty = 1.0f;
    if (psf_hand_init(&hand, &cfg) != 0) {
        for (;;) {
            /* thresholds do not fit the buffers: never drive a motor */
        }
    }
    for (;;) {
        in.tick = psf_hal_wait_tick();
        if (psf_hal_hand_command(&hcmd)) {
            /* grasp mode: the grasp layer issues the per-finger commands and the CMC target itself
             * (opposition, contact-pause, loading, lift flag); use one mode for a whole run */
            gin.tick = in.tick;
            for (ch = 0u; ch < (uint32_t)PSF_N_FINGERS; ++ch) {
                gin.code[ch] = psf_hal_read_adc(ch);
                gin.counts[ch] = psf_hal_read_encoder(ch);
            }
            gin.cmc_counts = psf_hal_read_encoder(PSF_HAL_CMC_CHANNEL);
            gin.command = hcmd;
            psf_hand_grasp_step(&hand, &gin, &gout);
            for (ch = 0u; ch < (uint32_t)PSF_N_FINGERS; ++ch) {
                psf_hal_write_pwm(ch, gout.hand.finger[ch].duty);
            }
            psf_hal_write_pwm(PSF_HAL_CMC_CHANNEL, gout.hand.cmc_duty);
            psf_hal_report_grasp(gin.tick, &gout);
            continue;
        }
        for (ch = 0u; ch < (uint32_t)PSF_N_FINGERS; ++ch) {
            in.code[ch] = psf_hal_read_adc(ch);
            in.counts[ch] = psf_hal_read_encoder(ch);
            in.command[ch] = psf_hal_host_command(ch);
        }
        in.cmc_counts = psf_hal_read_encoder(PSF_HAL_CMC_CHANNEL);
        in.cmc_enable = psf_hal_cmc_target(&target);
        in.cmc_target = target;
        psf_hand_step(&hand, &in, out);
        for (ch = 0u; ch < (uint32_t)PSF_N_FINGERS; ++ch) {
            psf_hal_write_pwm(ch, out->finger[ch].duty);
        }
        psf_hal_write_pwm(PSF_HAL_CMC_CHANNEL, out->cmc_duty);
        psf_hal_report(in.tick, out);
    }
}
