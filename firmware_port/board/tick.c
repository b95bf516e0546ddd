/* The 1 kHz control tick, its overrun counter and the watchdog (Teensy 4.1).
 *
 * Tick: SysTick on the RT1062's 100 kHz reference clock (CLKSOURCE = 0), reload 100 - 1, so the period is
 * exactly 1 ms whatever the core clock (ARMv7-M B3.3; PJRC's startup.c programs it the same way).
 *
 * Overrun: the main loop marks a tick busy from board_tick_wait until board_tick_done. An interrupt that
 * finds the previous tick still busy counts an overrun and marks its own tick as missed: the loop skips
 * it and takes the next one, so the tick numbers the core sees jump by two or more. A late tick is
 * therefore never silently stretched: the core reports FAULT_TICK_GAP and stops the motor (psf_fw.h),
 * and the host reads the count in the STATUS frame.
 *
 * Waiting: the loop polls the sensors' I2C scheduler (board/sensors.c) until the next tick, and latches
 * the ADC codes as the tick is taken, so a tick's codes are those of the round started at the previous
 * tick (hand_urdf.channels: "the control law of tick t+1 runs on conversions started at tick t").
 *
 * Watchdog: RTWDOG (WDOG3, RM rev. 3 ch. 58) on the 32.768 kHz LPO clock, timeout 328 counts = 10.0 ms,
 * fed only in board_tick_done: a loop that stops completing ticks for 10 ms (ten periods; a single
 * overrun does not trip it) resets the chip, and a reset leaves every PWM pin at its reset state (pads
 * in GPIO input mode, the driver-enable line pulled down: motors off). The power-down counters of WDOG1
 * and WDOG2, enabled at reset (they pull WDOG_B after 16 s), are switched off as NXP's SystemInit does. */
#include <stdbool.h>
#include <stdint.h>

#include "board.h"
#include "imxrt1062.h"

#define TICK_HZ 1000u
#define WATCHDOG_TIMEOUT_COUNTS 328u /* 328 / 32768 Hz = 10.01 ms */

static volatile uint32_t g_tick;     /* ticks since board_tick_start (wraps modulo 2^32) */
static volatile uint32_t g_skip;     /* a tick that started while the previous one was busy */
static volatile bool g_skip_valid;
static volatile bool g_busy;
static volatile uint32_t g_overruns;
static uint32_t g_last;              /* the tick handed out last (main loop only) */

void board_systick_isr(void)
{
    const uint32_t t = g_tick + 1u;
    if (g_busy) {
        ++g_overruns;
        g_skip = t;
        g_skip_valid = true;
    }
    g_tick = t;
}

void board_tick_start(void)
{
    g_tick = 0u;
    g_last = 0u;
    g_busy = false;
    g_skip_valid = false;
    g_overruns = 0u;
    SYST_CSR = 0u;
    SYST_RVR = SYSTICK_REF_HZ / TICK_HZ - 1u;
    SYST_CVR = 0u;
    /* SysTick priority 0x20 (SHPR3 bits 31:24): above the host link's UART interrupt (0x40) */
    SCB_SHPR3 = (SCB_SHPR3 & 0x00FFFFFFu) | (0x20u << 24);
    SYST_CSR = SYST_CSR_TICKINT | SYST_CSR_ENABLE; /* CLKSOURCE = 0: the 100 kHz reference */
}

uint32_t board_tick_wait(void)
{
    uint32_t t;
    for (;;) {
        t = g_tick;
        if (t != g_last && !(g_skip_valid && t == g_skip)) {
            break;
        }
        /* the idle time drives the ADCs' I2C rounds (their conversion waits have no interrupt), so the
         * loop polls instead of sleeping in WFI */
        board_sensors_poll();
    }
    g_skip_valid = false;
    g_last = t;
    g_busy = true;
    board_sensors_sample(); /* this tick's codes: the round that ran during the last tick */
    return t;
}

void board_tick_done(void)
{
    g_busy = false;
    /* refresh: one 32-bit write of the key (CMD32EN set at configuration) */
    RTWDOG_CNT = RTWDOG_REFRESH_KEY;
}

uint32_t board_tick_overruns(void)
{
    return g_overruns;
}

void board_watchdog_start(void)
{
    CCM_CCGR5 |= CCM_CCGR5_WDOG3;
    WDOG_WMCR(WDOG1_BASE) = 0u;
    WDOG_WMCR(WDOG2_BASE) = 0u;
    __asm__ volatile("cpsid i" ::: "memory"); /* the unlocked window is 255 bus clocks: no interrupt in it */
    /* unlock: one 32-bit write of the key when CMD32EN is set (RM 58.3.2), else its two 16-bit halves, low
     * half first (the order NXP's SystemInit uses, since the ROM may leave either mode) */
    if ((RTWDOG_CS & RTWDOG_CS_CMD32EN) != 0u) {
        RTWDOG_CNT = RTWDOG_UNLOCK_KEY;
    } else {
        RTWDOG_CNT = RTWDOG_UNLOCK_KEY & 0xFFFFu;
        RTWDOG_CNT = RTWDOG_UNLOCK_KEY >> 16;
    }
    while ((RTWDOG_CS & RTWDOG_CS_ULK) == 0u) {
    }
    RTWDOG_WIN = 0u;
    RTWDOG_TOVAL = WATCHDOG_TIMEOUT_COUNTS;
    RTWDOG_CS = RTWDOG_CS_EN | RTWDOG_CS_CLK_LPO | RTWDOG_CS_UPDATE | RTWDOG_CS_CMD32EN;
    while ((RTWDOG_CS & RTWDOG_CS_RCS) == 0u) { /* new configuration taken */
    }
    __asm__ volatile("cpsie i" ::: "memory");
}
