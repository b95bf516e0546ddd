/* ADS1015 conversions of the SEA potentiometers over one LPI2C bus: a non-blocking scheduler that the
 * board's idle loop polls (board/tick.c), hardware-free over lpi2c_io_t (tests/test_board_drivers.py runs it
 * over a model of the LPI2C and of the ADS1015s).
 *
 * ADS1015 (TI SBAS473): 12-bit, I2C address 0x48..0x4B by its ADDR pin, 4-input multiplexer. Each slot is
 * one single-shot conversion: write the Config register (pointer 0x01) with OS = 1 (start), MUX = AINk
 * against GND (100 + k), PGA +-4.096 V (the smallest range that covers V_ref = 3.3 V: 2 mV per code,
 * single-ended codes 0..2047, hand_urdf.params.TensionSensorParams), MODE = single-shot, DR = 3300 SPS
 * (the fastest), comparator off; wait for the conversion; read the Conversion register (pointer 0x00):
 * the code is bits 15:4 in two's complement. A single-ended input a few LSB below ground reads negative:
 * clamped to 0, the bottom of the core's code range.
 * Conversion wait: TI's rule for single-shot mode, 1.1 / DR + 20 us (the internal oscillator's +-10 % and
 * the wake-up), i.e. 353.3 us at 3300 SPS, counted from the end of the Config write and rounded up to the
 * 364 us (ADS_CONV_US, one 10 us step of margin). The scheduler's clock is any free-running uint32 counter
 * (differences taken modulo 2^32): the board passes the Cortex-M7 cycle counter and a wait of
 * ADS_CONV_US * 600 cycles, the tests a microsecond clock.
 *
 * Per tick (ads_bus_begin_tick at the tick start): the codes of the conversions completed since the last
 * tick are handed out, and every slot that did not complete (a NACK, a stuck bus, a conversion still
 * running, a bus too slow for its schedule) is PSF_HAL_ADC_FAIL, never the previous tick's value; then
 * a new round starts. One transaction is on the bus at a time; a device's next slot starts after its read.
 * The bus time of a transaction, in bit times (9 per byte incl. ACK, ~1 per START/STOP):
 *   Config write: S addr ptr hi lo P = 38     Conversion read: S addr ptr Sr addr d1 d0 P = 47
 * so one slot is 85 bit times (212.5 us at 400 kHz, 85 us at 1 MHz) plus the conversion wait. */
#ifndef BOARD_ADS1015_H
#define BOARD_ADS1015_H

#include <stdbool.h>
#include <stdint.h>

#include "lpi2c.h"

#define ADS_MAX_DEVICES 4u /* addresses 0x48..0x4B */
#define ADS_MAX_SLOTS 4u   /* multiplexer inputs */
#define ADS_MAX_CHANNELS 8u
#define ADS_FAIL (-1)      /* = PSF_HAL_ADC_FAIL */
#define ADS_CONV_US 364u   /* 1.1 / 3300 s + 20 us = 353.3 us, + one 10 us clock step */
#define ADS_MAX_WORDS 5u

/* Config register, less OS and MUX: PGA +-4.096 V (001), single-shot (MODE 1), DR 3300 SPS (110),
 * comparator disabled (COMP_QUE 11) */
#define ADS_CONFIG_BASE ((1u << 9) | (1u << 8) | (6u << 5) | 3u)
#define ADS_CONFIG_OS (1u << 15)
#define ADS_CONFIG_MUX_SINGLE(k) ((4u + ((uint32_t)(k) & 3u)) << 12)

typedef struct {
    uint8_t addr;                     /* 7-bit I2C address */
    uint8_t n_slots;                  /* conversions per tick, in order */
    uint8_t mux[ADS_MAX_SLOTS];       /* AIN input of each slot (single-ended) */
    uint8_t channel[ADS_MAX_SLOTS];   /* the channel whose code each slot gives, < ADS_MAX_CHANNELS */
} ads_device_t;

/* LPI2C master timing: the values written at init and after a reset of a stuck master */
typedef struct {
    uint32_t mccr0;
    uint32_t mcfgr1;
    uint32_t mcfgr2;
    uint32_t mcfgr3;
} lpi2c_timing_t;

typedef struct {
    lpi2c_io_t io;
    lpi2c_timing_t timing;
    const ads_device_t *dev;
    uint32_t n_dev;
    uint32_t conv_time; /* the conversion wait, in the units of now (ADS_CONV_US for a microsecond clock) */
    uint8_t state[ADS_MAX_DEVICES]; /* per device: next Config, converting, next read, done */
    uint8_t slot[ADS_MAX_DEVICES];
    uint32_t t_conv[ADS_MAX_DEVICES]; /* when its conversion started, in the units of now */
    uint16_t words[ADS_MAX_WORDS];  /* the transaction in flight: its MTDR words */
    uint8_t n_words;
    uint8_t n_pushed;
    int8_t cur;                     /* device of the transaction in flight, -1 none */
    uint8_t kind;                   /* 1 Config write, 2 Conversion read */
    bool recovering;                /* after an error: wait for the master to release the bus */
    int32_t code[ADS_MAX_CHANNELS]; /* this round's codes, ADS_FAIL until read */
    uint32_t n_nack;                /* transactions ended by NACK / arbitration / FIFO / pin-low errors */
    uint32_t n_late;                /* rounds cut at a tick start with work left */
} ads_bus_t;

/* the master programmed (timing, FIFOs, enabled) and a first round started at now */
void ads_bus_init(ads_bus_t *b, lpi2c_io_t io, const lpi2c_timing_t *timing, const ads_device_t *dev,
                  uint32_t n_dev, uint32_t conv_time, uint32_t now);
/* Tick start: the finished round's codes into codes[channel] (ADS_FAIL for every slot not completed) for
 * this bus's channels only; a round still running is cut (counted in n_late, the master reset if it is
 * stuck); the next round starts. codes may be NULL (discard). */
void ads_bus_begin_tick(ads_bus_t *b, uint32_t now, int32_t *codes);
/* Advances the round as far as the bus allows without waiting; call as often as possible. */
void ads_bus_step(ads_bus_t *b, uint32_t now);
/* true when every slot of the round has completed or failed */
bool ads_bus_round_done(const ads_bus_t *b);

#endif
