/* Sensor inputs of the Teensy 4.1 hand board: the five SEA potentiometers' ADS1015s, the six quadrature
 * encoders and the calibration record. The protocol pieces are hardware-free and tested on the host
 * (board/ads1015.c, board/quad.c, board/calrec.c; tests/test_board_drivers.py); this file only binds them
 * to registers.
 *
 * ADCs: five ADS1015s, one per SEA (AIN0 single-ended), on two LPI2C buses at 400 kHz, Fast mode (the
 * ADS1015's I2C modes are 100 kHz, 400 kHz and 3.4 MHz high-speed; 1 MHz is not one of them):
 *   LPI2C1  pins 19 SCL (AD_B1_00), 18 SDA (AD_B1_01), ALT3   0x48 index, 0x49 middle, 0x4A ring
 *   LPI2C3  pins 16 SCL (AD_B1_07), 17 SDA (AD_B1_06), ALT1   0x48 little, 0x49 thumb IP
 * Why five and not hand_urdf.channels' two multiplexed ones (3 + 2 conversions back to back per tick): a
 * single-shot slot is a 38-bit Config write, TI's 1.1 / DR + 20 us = 353 us conversion wait (364 us here)
 * and a 47-bit read; three slots on one ADS1015 take 3 x (95 + 364 + 117.5) = 1730 us at 400 kHz and
 * 3 x (38 + 364 + 47) = 1347 us at 1 MHz in this scheduler, and still 3 x (95 + 303) + 117.5 = 1311 us /
 * 3 x (38 + 303) + 47 = 1070 us with every read hidden under the next conversion and the nominal 303 us
 * conversion: the third slot never completes within the 1 ms tick and would be PSF_HAL_ADC_FAIL on every
 * tick (tests/test_board_drivers.py, on the channel table's layout: 2 of 5 channels per tick at 400 kHz,
 * 3 of 5 at 1 MHz). With one conversion per ADS1015, the n Config writes go out back to back, the first
 * read starts when the first device's wait ends and the reads follow one another: the round ends
 * 95 + 364 + 117.5 n us into the tick, 811.5 us on the three-device bus and 694 us on the two-device one
 * at 400 kHz (830 and 710 us in the test's 10 us-stepped model: 170 us of margin to the tick).
 * LPI2C timing from the 24 MHz oscillator root, PRESCALE 0 (the master counts 24 MHz): CLKLO 32 (tLOW
 * 33 cycles = 1.375 us >= Fast mode's 1.3 us), CLKHI 21 (tHIGH >= 0.92 us >= 0.6 us), SETHOLD 15 (START
 * setup/hold 0.67 us >= 0.6 us), DATAVD 8 (data valid 0.375 us <= 0.9 us), 2-cycle glitch filters; the SCL
 * period is CLKLO + CLKHI + 2 + the filter/rise latency (>= 5) = 60 cycles: 400 kHz at most, less with a
 * slow rise. Pin-low timeout 15 ms (RM: PINLOW in units of 256 cycles): a device holding SDA low is an
 * error, not a hang; the tick cuts a round long before it.
 *
 * Encoders: six channels counted in GPIO1 edge interrupts (both edges of both lines, board/quad.c's state
 * table), pins on GPIO1 16..31, one combined interrupt (IRQ 81):
 *   ch 0 index  A pin 14 (AD_B1_02, GPIO1_IO18)  B pin 15 (AD_B1_03, IO19)
 *   ch 1 middle A pin 40 (AD_B1_04, IO20)        B pin 41 (AD_B1_05, IO21)
 *   ch 2 ring   A pin 22 (AD_B1_08, IO24)        B pin 23 (AD_B1_09, IO25)
 *   ch 3 little A pin 20 (AD_B1_10, IO26)        B pin 21 (AD_B1_11, IO27)
 *   ch 4 thumb  A pin 38 (AD_B1_12, IO28)        B pin 39 (AD_B1_13, IO29)
 *   ch 5 CMC    A pin 26 (AD_B1_14, IO30)        B pin 27 (AD_B1_15, IO31)
 * (a board assumption, as the PWM pins are). The ENC quadrature decoders are not used: they take their
 * inputs through XBAR1 from the XBAR-capable pads (Teensy pins 0-5, 7, 8, 30, 31, 33 in PJRC's QuadEncoder
 * pin table), and of those this board already uses 0, 1 (LPUART6 host link, board/link.c), 2, 4, 5, 33
 * (FlexPWM) and 7, 8 (direction lines, board/pwm.c): the three left (3, 30, 31) make one A/B pair. Rather
 * than one channel in an ENC module and five in interrupts, all six use the one decoder the tests check,
 * which the count rate below allows.
 * Rate: the motor's top speed is 28.9 mm/s of tendon at 4.55 um per count (MotorParams: 380:1, 12 CPR,
 * 3.3 mm spool), 6356 counts/s, i.e. >= 157 us between edges in an ideal quadrature; the CMC's 1.2 rad/s
 * at 603:1 and 12 CPR is 1382 counts/s. All six at full speed are 33.2 k interrupts/s. An edge is missed
 * only when a line changes twice between two interrupt entries; the handler is 33 instructions plus six
 * calls of quad_sample's 25 (arm-none-eabi-objdump of the image), about 0.3 us at 600 MHz from cache, so
 * the decoder follows edges up to ~1 us apart: >100 times the 157 us of the top speed, at ~1 % of the
 * CPU with all six at full speed. A miss shows as an illegal transition (board_encoder_errors), never as
 * a wrong direction.
 *
 * Calibration: the record of board/calrec.h in its own flash sector (section .calib of teensy41.ld, not
 * in the image: flashing the firmware does not overwrite a board's calibration; board/calrec.py writes
 * the sector's Intel hex). Missing or corrupt: board_sensors_init fails, and the board never drives. */
#include <stdbool.h>
#include <stdint.h>

#include "ads1015.h"
#include "board.h"
#include "calrec.h"
#include "imxrt1062.h"
#include "psf_hal.h"
#include "quad.h"

#define N_PSF 5u
#define N_ENC 6u
#define CORE_HZ 600000000u
#define CYCLES_PER_US (CORE_HZ / 1000000u)

extern const uint8_t __calib_start[];

static const ads_device_t BUS1_DEV[3] = {
    {0x48u, 1u, {0u}, {0u}},
    {0x49u, 1u, {0u}, {1u}},
    {0x4Au, 1u, {0u}, {2u}},
};
static const ads_device_t BUS3_DEV[2] = {
    {0x48u, 1u, {0u}, {3u}},
    {0x49u, 1u, {0u}, {4u}},
};
static const lpi2c_timing_t TIMING_400K = {
    LPI2C_MCCR0_CLKLO(32) | LPI2C_MCCR0_CLKHI(21) | LPI2C_MCCR0_SETHOLD(15) | LPI2C_MCCR0_DATAVD(8),
    LPI2C_MCFGR1_PRESCALE(0),
    LPI2C_MCFGR2_FILTSDA(2) | LPI2C_MCFGR2_FILTSCL(2) | LPI2C_MCFGR2_BUSIDLE(3600),
    LPI2C_MCFGR3_PINLOW(15000u * 24u / 256u + 1u),
};

/* encoder line bits in GPIO1 (A, B per channel) */
static const uint8_t ENC_A[N_ENC] = {18u, 20u, 24u, 26u, 28u, 30u};
static const uint8_t ENC_B[N_ENC] = {19u, 21u, 25u, 27u, 29u, 31u};
static const uint8_t ENC_PAD[2u * N_ENC] = {2u, 3u, 4u, 5u, 8u, 9u, 10u, 11u, 12u, 13u, 14u, 15u};

static ads_bus_t g_bus1;
static ads_bus_t g_bus3;
static int32_t g_code[ADS_MAX_CHANNELS];
static quad_t g_quad[N_ENC];
static calrec_t g_cal;
static bool g_ready; /* the buses are set up: polling them is safe */
static uint32_t g_enc_mask; /* the encoder lines' GPIO1 bits */

static uint32_t reg_rd(void *ctx, uint32_t off)
{
    return REG32((uint32_t)(uintptr_t)ctx + off);
}

static void reg_wr(void *ctx, uint32_t off, uint32_t v)
{
    REG32((uint32_t)(uintptr_t)ctx + off) = v;
}

static uint32_t now_cycles(void)
{
    return ARM_DWT_CYCCNT;
}

static void i2c_pins(void)
{
    const uint32_t pad = PAD_ODE | PAD_SRE | PAD_DSE(4) | PAD_SPEED(1) | PAD_PKE | PAD_PUE | PAD_PUS(3);
    CCM_CSCDR2 = (CCM_CSCDR2 & ~CCM_CSCDR2_LPI2C_CLK_PODF_MASK) | CCM_CSCDR2_LPI2C_CLK_SEL_OSC;
    CCM_CCGR2 |= CCM_CCGR2_LPI2C1 | CCM_CCGR2_LPI2C3;
    PAD_AD_B1(0u) = pad;
    PAD_AD_B1(1u) = pad;
    PAD_AD_B1(6u) = pad;
    PAD_AD_B1(7u) = pad;
    MUX_AD_B1(0u) = 3u | IOMUXC_MUX_SION; /* LPI2C1_SCL */
    MUX_AD_B1(1u) = 3u | IOMUXC_MUX_SION; /* LPI2C1_SDA */
    MUX_AD_B1(7u) = 1u | IOMUXC_MUX_SION; /* LPI2C3_SCL */
    MUX_AD_B1(6u) = 1u | IOMUXC_MUX_SION; /* LPI2C3_SDA */
    IOMUXC_LPI2C1_SCL_SELECT_INPUT = 1u;  /* daisy: GPIO_AD_B1_00 */
    IOMUXC_LPI2C1_SDA_SELECT_INPUT = 1u;  /* GPIO_AD_B1_01 */
    IOMUXC_LPI2C3_SCL_SELECT_INPUT = 2u;  /* GPIO_AD_B1_07 */
    IOMUXC_LPI2C3_SDA_SELECT_INPUT = 2u;  /* GPIO_AD_B1_06 */
}

static void encoder_pins(void)
{
    uint32_t i;
    uint32_t mask = 0u;
    uint32_t psr;
    CCM_CCGR1 |= CCM_CCGR1_GPIO1;
    IOMUXC_GPR_GPR26 = 0u; /* the pads on the standard GPIO1 (its interrupt), not the fast GPIO6 */
    for (i = 0u; i < 2u * N_ENC; ++i) {
        PAD_AD_B1(ENC_PAD[i]) = PAD_HYS | PAD_PKE | PAD_PUE | PAD_PUS(2); /* Schmitt input, 100 k up */
        MUX_AD_B1(ENC_PAD[i]) = 5u;                                      /* ALT5: GPIO1 */
    }
    for (i = 0u; i < N_ENC; ++i) {
        mask |= (1u << ENC_A[i]) | (1u << ENC_B[i]);
    }
    GPIO1_GDIR &= ~mask;
    psr = GPIO1_PSR;
    for (i = 0u; i < N_ENC; ++i) {
        quad_init(&g_quad[i], psr & (1u << ENC_A[i]), psr & (1u << ENC_B[i]));
    }
    g_enc_mask = mask;
    GPIO1_EDGE_SEL |= mask;
    GPIO1_ISR = mask;
    GPIO1_IMR |= mask;
    NVIC_IPR8(IRQ_GPIO1_16_31) = 0x10u; /* above the SysTick (0x20): an edge is never held by the tick */
    NVIC_ISER(IRQ_GPIO1_16_31 / 32u) = 1u << (IRQ_GPIO1_16_31 % 32u);
}

void board_gpio1_hi_isr(void)
{
    uint32_t i;
    uint32_t psr;
    GPIO1_ISR = GPIO1_ISR & g_enc_mask; /* acknowledge first: an edge after the read below interrupts again */
    psr = GPIO1_PSR;
    for (i = 0u; i < N_ENC; ++i) {
        (void)quad_sample(&g_quad[i], psr & (1u << ENC_A[i]), psr & (1u << ENC_B[i]));
    }
    __asm__ volatile("dsb" ::: "memory"); /* the ISR write has reached GPIO1 before the return */
}

int board_sensors_init(void)
{
    const lpi2c_io_t io1 = {reg_rd, reg_wr, (void *)(uintptr_t)LPI2C1_BASE};
    const lpi2c_io_t io3 = {reg_rd, reg_wr, (void *)(uintptr_t)LPI2C3_BASE};
    const uint32_t wait = ADS_CONV_US * CYCLES_PER_US;
    uint32_t t0;
    uint32_t i;
    if (calrec_parse(__calib_start, &g_cal) != CALREC_OK) {
        return 1;
    }
    ARM_DWT_LAR = ARM_DWT_LAR_KEY;
    ARM_DEMCR |= ARM_DEMCR_TRCENA;
    ARM_DWT_CTRL |= ARM_DWT_CTRL_CYCCNTENA;
    i2c_pins();
    encoder_pins();
    /* one whole round, waited for: every ADS1015 must answer before a motor may run */
    t0 = now_cycles();
    ads_bus_init(&g_bus1, io1, &TIMING_400K, BUS1_DEV, 3u, wait, t0);
    ads_bus_init(&g_bus3, io3, &TIMING_400K, BUS3_DEV, 2u, wait, t0);
    g_ready = true;
    while (!(ads_bus_round_done(&g_bus1) && ads_bus_round_done(&g_bus3)) &&
           now_cycles() - t0 < 2000u * CYCLES_PER_US) {
        board_sensors_poll();
    }
    ads_bus_begin_tick(&g_bus1, now_cycles(), g_code);
    ads_bus_begin_tick(&g_bus3, now_cycles(), g_code);
    for (i = 0u; i < N_PSF; ++i) {
        if (g_code[i] == ADS_FAIL) {
            return 2;
        }
        g_code[i] = ADS_FAIL; /* the first tick gets the round started here, not this one */
    }
    return 0;
}

void board_sensors_poll(void)
{
    const uint32_t t = now_cycles();
    if (!g_ready) {
        return;
    }
    ads_bus_step(&g_bus1, t);
    ads_bus_step(&g_bus3, t);
}

void board_sensors_sample(void)
{
    const uint32_t t = now_cycles();
    if (!g_ready) {
        return;
    }
    ads_bus_begin_tick(&g_bus1, t, g_code);
    ads_bus_begin_tick(&g_bus3, t, g_code);
}

int32_t board_adc_read(uint32_t channel)
{
    return channel < N_PSF ? g_code[channel] : PSF_HAL_ADC_FAIL;
}

int32_t board_encoder_read(uint32_t channel)
{
    return channel < N_ENC ? g_quad[channel].count : 0; /* one aligned 32-bit load: atomic on the M7 */
}

uint32_t board_encoder_errors(uint32_t channel)
{
    return channel < N_ENC ? g_quad[channel].errors : 0u;
}

void board_calibration(uint32_t channel, float *slope, float *intercept)
{
    const uint32_t c = channel < N_PSF ? channel : 0u;
    *slope = g_cal.slope[c];
    *intercept = g_cal.intercept[c];
}

float board_metres_per_count(void)
{
    return g_cal.metres_per_count;
}
