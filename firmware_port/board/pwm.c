/* Motor outputs of the Teensy 4.1 hand board: six H-bridges (channels 0..4 the PSF modules, 5 the thumb
 * CMC), each driven by one FlexPWM output (magnitude) and one GPIO (direction), all gated by one shared
 * driver-enable GPIO (active high, pulled down on the board: low during reset and boot).
 *
 * Wiring (a board assumption, not in the paper; Teensy pin -> pad -> function, RM rev. 3 ch. 10 and
 * PJRC's pwm.c pin table):
 *   ch 0  pin 4  EMC_06  FLEXPWM2 SM0 A (ALT1)   dir pin 10 B0_00 GPIO2_IO00
 *   ch 1  pin 33 EMC_07  FLEXPWM2 SM0 B (ALT1)   dir pin 12 B0_01 GPIO2_IO01
 *   ch 2  pin 5  EMC_08  FLEXPWM2 SM1 A (ALT1)   dir pin 11 B0_02 GPIO2_IO02
 *   ch 3  pin 6  B0_10   FLEXPWM2 SM2 A (ALT2)   dir pin 8  B1_00 GPIO2_IO16
 *   ch 4  pin 9  B0_11   FLEXPWM2 SM2 B (ALT2)   dir pin 7  B1_01 GPIO2_IO17
 *   ch 5  pin 2  EMC_04  FLEXPWM4 SM2 A (ALT1)   dir pad B1_02 GPIO2_IO18
 *   driver enable: pin 13 B0_03 GPIO2_IO03 (the on-board LED: lit while motors may run)
 *
 * Each submodule counts 0 .. VAL1 = PWM_PERIOD - 1 in independent mode (no complementary pair, no dead
 * time); output A is high from VAL2 = 0 to VAL3, B from VAL4 = 0 to VAL5: duty = VAL3 / PWM_PERIOD.
 * 20 kHz (PWM_PERIOD = 7500 at the 150 MHz IPG clock) is above hearing and well above the motor's
 * electrical corner; the register sequence follows PJRC's flexpwm_init (faults off, LDOK to load). */
#include <stdbool.h>
#include <stdint.h>

#include "board.h"
#include "imxrt1062.h"

#define N_CHANNELS 6u
#define PWM_HZ 20000u
#define PWM_PERIOD (PWM_IPG_HZ / PWM_HZ) /* 7500 counts */
#define ENABLE_BIT 3u

typedef struct {
    uint32_t base;    /* FlexPWM module */
    uint32_t sm;      /* submodule 0..3 */
    bool b;           /* output B (else A) */
    uint32_t dir_bit; /* GPIO2 bit of the direction pin */
} pwm_channel_t;

static const pwm_channel_t CH[N_CHANNELS] = {
    {FLEXPWM2_BASE, 0u, false, 0u}, {FLEXPWM2_BASE, 0u, true, 1u},  {FLEXPWM2_BASE, 1u, false, 2u},
    {FLEXPWM2_BASE, 2u, false, 16u}, {FLEXPWM2_BASE, 2u, true, 17u}, {FLEXPWM4_BASE, 2u, false, 18u},
};

static void set_compare(const pwm_channel_t *c, uint16_t counts)
{
    if (c->b) {
        PWM_SM(c->base, c->sm, PWM_SM_VAL5) = counts;
    } else {
        PWM_SM(c->base, c->sm, PWM_SM_VAL3) = counts;
    }
    PWM_MCTRL(c->base) |= (uint16_t)PWM_MCTRL_LDOK(1u << c->sm);
}

void board_pwm_off(void)
{
    uint32_t i;
    /* driver enable low first: the bridges float the motors even if a PWM register write below is lost */
    GPIO2_DR_CLEAR = 1u << ENABLE_BIT;
    for (i = 0u; i < N_CHANNELS; ++i) {
        PWM_SM(CH[i].base, CH[i].sm, PWM_SM_VAL3) = 0u;
        PWM_SM(CH[i].base, CH[i].sm, PWM_SM_VAL5) = 0u;
    }
    PWM_MCTRL(FLEXPWM2_BASE) |= (uint16_t)PWM_MCTRL_LDOK(0xFu);
    PWM_MCTRL(FLEXPWM4_BASE) |= (uint16_t)PWM_MCTRL_LDOK(0xFu);
}

static void module_init(uint32_t base, uint32_t sm_mask)
{
    uint32_t sm;
    PWM_FCTRL0(base) = (uint16_t)(0xFu << 12); /* fault inputs active high: unconnected (low) = no fault */
    PWM_FSTS0(base) = 0x000Fu;
    PWM_FFILT0(base) = 0u;
    PWM_MCTRL(base) |= (uint16_t)PWM_MCTRL_CLDOK(sm_mask);
    for (sm = 0u; sm < 4u; ++sm) {
        if ((sm_mask & (1u << sm)) == 0u) {
            continue;
        }
        PWM_SM(base, sm, PWM_SM_CTRL2) = (uint16_t)PWM_CTRL2_INDEP;
        PWM_SM(base, sm, PWM_SM_CTRL) = (uint16_t)PWM_CTRL_FULL;
        PWM_SM(base, sm, PWM_SM_OCTRL) = 0u;
        PWM_SM(base, sm, PWM_SM_DISMAP0) = 0u;
        PWM_SM(base, sm, PWM_SM_DTCNT0) = 0u;
        PWM_SM(base, sm, PWM_SM_INIT) = 0u;
        PWM_SM(base, sm, PWM_SM_VAL0) = 0u;
        PWM_SM(base, sm, PWM_SM_VAL1) = (uint16_t)(PWM_PERIOD - 1u);
        PWM_SM(base, sm, PWM_SM_VAL2) = 0u;
        PWM_SM(base, sm, PWM_SM_VAL3) = 0u;
        PWM_SM(base, sm, PWM_SM_VAL4) = 0u;
        PWM_SM(base, sm, PWM_SM_VAL5) = 0u;
    }
    PWM_MCTRL(base) |= (uint16_t)(PWM_MCTRL_LDOK(sm_mask) | PWM_MCTRL_RUN(sm_mask));
}

void board_pwm_init(void)
{
    uint32_t i;
    uint32_t dir_mask = 1u << ENABLE_BIT;
    CCM_CCGR0 |= CCM_CCGR0_GPIO2;
    CCM_CCGR4 |= CCM_CCGR4_PWM2 | CCM_CCGR4_PWM4;
    /* GPIO first, all low and outputs, so that the enable line is driven low before any PWM pin is live */
    for (i = 0u; i < N_CHANNELS; ++i) {
        dir_mask |= 1u << CH[i].dir_bit;
    }
    GPIO2_DR_CLEAR = dir_mask;
    GPIO2_GDIR |= dir_mask;
    IOMUXC_MUX(MUX_GPIO_B0_00) = 5u;
    IOMUXC_MUX(MUX_GPIO_B0_01) = 5u;
    IOMUXC_MUX(MUX_GPIO_B0_02) = 5u;
    IOMUXC_MUX(MUX_GPIO_B0_03) = 5u;
    IOMUXC_MUX(MUX_GPIO_B1_00) = 5u;
    IOMUXC_MUX(MUX_GPIO_B1_01) = 5u;
    IOMUXC_MUX(MUX_GPIO_B1_02) = 5u;
    module_init(FLEXPWM2_BASE, 0x7u);
    module_init(FLEXPWM4_BASE, 0x4u);
    PWM_OUTEN(FLEXPWM2_BASE) = (uint16_t)(PWM_OUTEN_A(0u) | PWM_OUTEN_B(0u) | PWM_OUTEN_A(1u) | PWM_OUTEN_A(2u) |
                                          PWM_OUTEN_B(2u));
    PWM_OUTEN(FLEXPWM4_BASE) = (uint16_t)PWM_OUTEN_A(2u);
    IOMUXC_MUX(MUX_GPIO_EMC_06) = 1u;
    IOMUXC_MUX(MUX_GPIO_EMC_07) = 1u;
    IOMUXC_MUX(MUX_GPIO_EMC_08) = 1u;
    IOMUXC_MUX(MUX_GPIO_B0_10) = 2u;
    IOMUXC_MUX(MUX_GPIO_B0_11) = 2u;
    IOMUXC_MUX(MUX_GPIO_EMC_04) = 1u;
    board_pwm_off();
}

void board_pwm_write(uint32_t channel, float duty)
{
    const pwm_channel_t *c;
    float mag;
    if (channel >= N_CHANNELS) {
        return;
    }
    c = &CH[channel];
    /* NaN compares false both ways and lands on 0: a non-finite duty never drives */
    mag = duty > 0.0f ? duty : duty < 0.0f ? -duty : 0.0f;
    if (!(mag <= 1.0f)) {
        mag = mag > 1.0f ? 1.0f : 0.0f;
    }
    if (duty < 0.0f) {
        GPIO2_DR_SET = 1u << c->dir_bit;
    } else {
        GPIO2_DR_CLEAR = 1u << c->dir_bit;
    }
    set_compare(c, (uint16_t)(mag * (float)PWM_PERIOD + 0.5f));
    GPIO2_DR_SET = 1u << ENABLE_BIT;
}
