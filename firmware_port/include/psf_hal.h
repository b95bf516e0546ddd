/* Board hardware abstraction: what the core never touches. Implemented by the board support package
 * (Teensy 4.1: ADS1015 over I2C, quadrature decoders, FlexPWM + H-bridges); board/main.c wires it to
 * the core. Channels 0..4 are the PSF modules (index, middle, ring, little, thumb IP), 5 the thumb CMC. */
#ifndef PSF_HAL_H
#define PSF_HAL_H

#include <stdbool.h>
#include <stdint.h>

#include "psf_fw.h"

#define PSF_HAL_CMC_CHANNEL 5u

/* Blocks until the next 1 kHz tick; returns its number (the core faults on a gap, so a missed
 * deadline shows as FAULT_TICK_GAP instead of a silent stretch of the control period). */
int32_t psf_hal_wait_tick(void);
int32_t psf_hal_read_adc(uint32_t channel);     /* ADS1015 single-ended code 0..2047 */
int32_t psf_hal_read_encoder(uint32_t channel); /* accumulated quadrature counts */
void psf_hal_write_pwm(uint32_t channel, float duty); /* duty in [-1, 1], sign = direction */
/* Per-channel calibration of eq. (3) from non-volatile storage. */
void psf_hal_calibration(uint32_t channel, float *slope, float *intercept);
float psf_hal_metres_per_count(void);
/* Host link: this tick's command for a channel (PSF_CMD_NONE if none) and the CMC position command. */
psf_command_t psf_hal_host_command(uint32_t channel);
bool psf_hal_cmc_target(int32_t *target_counts);
/* Host link: report this tick's outputs (events, states, estimates). */
void psf_hal_report(int32_t tick, const psf_hand_out_t *out);
/* Host link, grasp mode: true when the host drives the hand by hand commands (the grasp layer,
 * psf_hand_grasp_step) instead of per-channel commands; *command is this tick's (PSF_HCMD_NONE if none). */
bool psf_hal_hand_command(psf_hand_command_t *command);
/* Host link, grasp mode: report this tick's grasp-layer output (phase, lift flag, hand events). */
void psf_hal_report_grasp(int32_t tick, const psf_grasp_out_t *out);

#endif
