/* Clock tree of the Teensy 4.1 image: ARM core 600 MHz, IPG (peripheral bus) 150 MHz.
 *
 * Programmed here rather than taken from the boot ROM because the FlexPWM period (board/pwm.c: 7500 counts
 * for 20 kHz) and the sensors' cycle clock (board/sensors.c: 600 cycles per us) are computed from these two
 * frequencies, and the ROM leaves the core at the fused boot frequency (396 or 528 MHz, RM 9.5 / the
 * ROM's clock table), with an IPG clock that follows it: the PWM would run at 13-18 kHz instead of 20 and
 * every sensor wait would be off by the same ratio.
 * Sequence (RM 14.5 "Clock switching", the order PJRC's set_arm_clock uses):
 *   1. core voltage 1.25 V (DCDC_REG3 TRG 18), needed above 528 MHz, and wait for DC_OK;
 *   2. run the core from the 24 MHz oscillator (PERIPH_CLK2_SEL = osc, PERIPH_CLK_SEL = 1) while PLL1
 *      changes; wait for each handshake (CDHIPR);
 *   3. PLL1 (ARM PLL) = 24 MHz * 100 / 2 = 1200 MHz (DIV_SELECT 100), wait LOCK;
 *   4. ARM_PODF /2 -> 600 MHz; AHB_PODF /1 (the core clock is the AHB root); IPG_PODF /4 -> 150 MHz;
 *   5. PRE_PERIPH_CLK_SEL = divided PLL1, then PERIPH_CLK_SEL = 0 back onto it.
 * Every wait is bounded: a PLL that does not lock or a handshake that never clears returns nonzero, and
 * psf_hal_init reports an init failure (outputs stay off). Runs with the UART, LPI2C and SysTick on
 * their own oscillator-derived roots, so none of them changes rate. */
#include <stdint.h>

#include "board.h"
#include "imxrt1062.h"

#define WAIT_LIMIT 2000000u /* polls: > 10 ms even at 600 MHz, far above the PLL's ~100 us lock time */
#define CORE_MV 1250u
#define PLL1_DIV 100u       /* 24 MHz * 100 / 2 = 1200 MHz */
#define ARM_PODF 1u         /* /2 -> 600 MHz */
#define AHB_PODF 0u         /* /1 */
#define IPG_PODF 3u         /* /4 -> 150 MHz = PWM_IPG_HZ */

static int wait_clear(uint32_t bits)
{
    uint32_t n;
    for (n = 0u; n < WAIT_LIMIT; ++n) {
        if ((CCM_CDHIPR & bits) == 0u) {
            return 0;
        }
    }
    return 1;
}

int board_clocks_init(void)
{
    uint32_t n;
    uint32_t v;
    const uint32_t trg = (CORE_MV - 800u) / 25u;
    v = DCDC_REG3;
    if ((v & DCDC_REG3_TRG_MASK) < trg) {
        DCDC_REG3 = (v & ~DCDC_REG3_TRG_MASK) | trg;
        for (n = 0u; n < WAIT_LIMIT && (DCDC_REG0 & DCDC_REG0_STS_DC_OK) == 0u; ++n) {
        }
        if (n == WAIT_LIMIT) {
            return 1;
        }
    }
    /* core onto the 24 MHz oscillator */
    CCM_CBCDR &= ~CCM_CBCDR_PERIPH_CLK2_PODF_MASK;
    CCM_CBCMR = (CCM_CBCMR & ~CCM_CBCMR_PERIPH_CLK2_SEL_MASK) | CCM_CBCMR_PERIPH_CLK2_SEL_OSC;
    if (wait_clear(CCM_CDHIPR_PERIPH2_CLK_SEL_BUSY) != 0) {
        return 2;
    }
    CCM_CBCDR |= CCM_CBCDR_PERIPH_CLK_SEL;
    if (wait_clear(CCM_CDHIPR_PERIPH_CLK_SEL_BUSY) != 0) {
        return 3;
    }
    /* PLL1 to 1200 MHz */
    CCM_ANALOG_PLL_ARM = CCM_ANALOG_PLL_ARM_POWERDOWN;
    CCM_ANALOG_PLL_ARM = CCM_ANALOG_PLL_ARM_ENABLE | CCM_ANALOG_PLL_ARM_DIV_SELECT(PLL1_DIV);
    for (n = 0u; n < WAIT_LIMIT && (CCM_ANALOG_PLL_ARM & CCM_ANALOG_PLL_ARM_LOCK) == 0u; ++n) {
    }
    if (n == WAIT_LIMIT) {
        return 4;
    }
    CCM_CACRR = ARM_PODF;
    if (wait_clear(CCM_CDHIPR_ARM_PODF_BUSY) != 0) {
        return 5;
    }
    CCM_CBCDR = (CCM_CBCDR & ~(CCM_CBCDR_AHB_PODF_MASK | CCM_CBCDR_IPG_PODF_MASK)) | CCM_CBCDR_AHB_PODF(AHB_PODF) |
                CCM_CBCDR_IPG_PODF(IPG_PODF);
    if (wait_clear(CCM_CDHIPR_AHB_PODF_BUSY) != 0) {
        return 6;
    }
    /* core back onto the (divided) PLL1 */
    CCM_CBCMR = (CCM_CBCMR & ~CCM_CBCMR_PRE_PERIPH_CLK_SEL_MASK) | CCM_CBCMR_PRE_PERIPH_CLK_SEL_PLL1;
    CCM_CBCDR &= ~CCM_CBCDR_PERIPH_CLK_SEL;
    if (wait_clear(CCM_CDHIPR_PERIPH_CLK_SEL_BUSY) != 0) {
        return 7;
    }
    return 0;
}
