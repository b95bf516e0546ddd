/* Board hardware abstraction: what the core never touches. Implemented by the board support package
 * (board/hal.c for the Teensy 4.1 over the board files: clocks (600 MHz core, 150 MHz IPG), SysTick tick,
 * RTWDOG, FlexPWM + H-bridges, LPUART6 host link with the frame of psf_frame.h, five ADS1015s on two LPI2C
 * buses, six quadrature encoders in GPIO edge interrupts, the calibration record in its own flash sector:
 * board/sensors.c); board/main.c wires it to the core. Channels 0..4 are the PSF modules (index, middle,
 * ring, little, thumb IP), 5 the thumb CMC. Ticks are the board's free-running 1 kHz counter, modulo 2^32. */
#ifndef PSF_HAL_H
#define PSF_HAL_H

#include <stdbool.h>
#include <stdint.h>

#include "psf_fw.h"

#define PSF_HAL_CMC_CHANNEL 5u

/* Board bring-up: motor outputs (left off), host link, clocks, sensors, tick timer. 0 on success; nonzero
 * when the board cannot run the core as specified (a PLL that does not lock, no or a corrupt calibration
 * record, an ADS1015 that does not answer, the FPU not at its reset rounding mode): outputs stay off. Starts no watchdog (psf_hal_watchdog_start does, once the loop is about to run). */
int psf_hal_init(void);
void psf_hal_watchdog_start(void);
/* Every PWM output to zero and the H-bridge drivers disabled. Callable any time. */
void psf_hal_outputs_off(void);
/* Blocks until the next 1 kHz tick; returns its number. A tick that begins while the previous one's work
 * has not finished (psf_hal_tick_done not yet called) is an overrun: it is counted and skipped, so the
 * returned numbers jump and the core faults on the gap (FAULT_TICK_GAP) instead of silently stretching
 * the control period. */
uint32_t psf_hal_wait_tick(void);
/* This tick's work is done: clears the busy mark and feeds the watchdog (the only place it is fed). */
void psf_hal_tick_done(void);
uint32_t psf_hal_overruns(void);
/* Reads the host link's received bytes, decodes frames and latches their commands; true while a valid
 * frame arrived within PSF_LINK_TIMEOUT_TICKS of tick (psf_frame.h). Call once per tick, first. */
bool psf_hal_link_poll(uint32_t tick);

/* ADS1015 single-ended code 0..2047 of the conversion round that ran during the previous tick, or
 * PSF_HAL_ADC_FAIL (-1) when that channel's conversion did not complete in it (I2C NACK or error, a stuck
 * bus, a round cut by the tick; never the value of an older round): outside every valid window, so the core faults with FAULT_ADC_RANGE and the
 * motor off instead of acting on a stale value (envs/faults.py's sensor_dropout models it). */
#define PSF_HAL_ADC_FAIL (-1)
int32_t psf_hal_read_adc(uint32_t channel);
int32_t psf_hal_read_encoder(uint32_t channel); /* accumulated quadrature counts */
void psf_hal_write_pwm(uint32_t channel, float duty); /* duty in [-1, 1], sign = direction */
/* Per-channel calibration of eq. (3) and metres per encoder count, from the board's calibration record
 * (board/calrec.h), read at init. */
void psf_hal_calibration(uint32_t channel, float *slope, float *intercept);
float psf_hal_metres_per_count(void);
/* Host link: this tick's command for a channel (PSF_CMD_NONE if none; each latched command is handed out
 * once) and the CMC position command. */
psf_command_t psf_hal_host_command(uint32_t channel);
bool psf_hal_cmc_target(int32_t *target_counts);
/* Host link: report this tick's outputs (events, states). */
void psf_hal_report(uint32_t tick, const psf_hand_out_t *out);
/* Host link, grasp mode: true when the host drives the hand by hand commands (the grasp layer,
 * psf_hand_grasp_step) instead of per-channel commands; *command is this tick's (PSF_HCMD_NONE if none). */
bool psf_hal_hand_command(psf_hand_command_t *command);
/* Host link, grasp mode: report this tick's grasp-layer output (phase, lift flag, hand events). */
void psf_hal_report_grasp(uint32_t tick, const psf_grasp_out_t *out);
/* Host link: the core refused its configuration; outputs are off for good (STATUS flag INIT_FAULT). */
void psf_hal_report_init_fault(uint32_t tick);

#endif
