/* Board-internal interface between the Teensy 4.1 board files (startup, tick, pwm, sensors, link) and
 * hal.c, which builds psf_hal.h on it without touching a register. The core never includes it: the core
 * sees only psf_hal.h. board/sim_board.c implements the same interface on the host, so that the tests run
 * board/main.c and board/hal.c unchanged (tests/test_board_image.py). */
#ifndef BOARD_H
#define BOARD_H

#include <stdbool.h>
#include <stdint.h>

/* startup.c */
bool board_fpscr_at_reset(void);

/* clocks.c: ARM core 600 MHz, IPG 150 MHz (the PWM period and the sensors' cycle clock assume them);
 * 0 on success, nonzero when a PLL does not lock or a clock switch does not complete */
int board_clocks_init(void);

/* pwm.c: six H-bridge channels (0..4 PSF modules, 5 thumb CMC), PWM magnitude + direction pin, one
 * shared driver-enable pin. board_pwm_off is safe to call at any time, from any context, even before
 * board_pwm_init (it only writes registers to their off values). */
void board_pwm_init(void);
void board_pwm_off(void);
void board_pwm_write(uint32_t channel, float duty);

/* tick.c: SysTick at 1 kHz with overrun counting, RTWDOG fed once per completed tick */
void board_tick_start(void);
uint32_t board_tick_wait(void);
void board_tick_done(void);
uint32_t board_tick_overruns(void);
void board_watchdog_start(void);
void board_systick_isr(void);

/* sensors.c: the ADS1015 codes and encoder counts, and the channels' calibration.
 * board_sensors_init reads the calibration record (board/calrec.h), sets up the ADCs' buses and the
 * encoder interrupts and runs one whole conversion round: 0 on success, nonzero when the record is
 * missing or corrupt or an ADS1015 does not answer (the board must not drive). board_sensors_sample (at
 * each tick start, from board_tick_wait) latches the last round's codes and starts the next round;
 * board_sensors_poll (the idle loop) advances the round. */
int board_sensors_init(void);
void board_sensors_sample(void);
void board_sensors_poll(void);
/* this tick's code 0..2047, PSF_HAL_ADC_FAIL when its conversion did not complete in the last tick */
int32_t board_adc_read(uint32_t channel);
int32_t board_encoder_read(uint32_t channel);
uint32_t board_encoder_errors(uint32_t channel); /* illegal quadrature transitions seen */
void board_gpio1_hi_isr(void);                   /* GPIO1 16..31 edges: the encoder lines */
void board_calibration(uint32_t channel, float *slope, float *intercept);
float board_metres_per_count(void);

/* link.c: LPUART6 at 1 Mbaud, interrupt-driven ring buffers */
void board_link_init(void);
/* next received byte into *b; false when none is waiting */
bool board_link_getc(uint8_t *b);
/* queues n bytes for sending; false (nothing queued) when the ring has no room for all of them */
bool board_link_send(const uint8_t *data, uint32_t n);
void board_lpuart6_isr(void);

#endif
