/* Host double of the board files (board.h) for the tests: board/main.c, board/hal.c, src/psf_frame.c and
 * the core run unchanged on the host against a scripted host link and a minimal plant, so that the
 * board's fail-safe rules are exercised by the test suite (tests/test_board_image.py). Never in the image.
 *
 * Plant: every channel reads ADC code 200 +- 1 LSB of noise (a valid reading, 12 N by the nominal eq. (3)
 * calibration; the noise keeps the stuck-ADC rule quiet, as a real converter does) and its encoder turns
 * 5 counts per tick while the channel is driven at |duty| >= 0.5 (the free-flexion rate of
 * test_firmware_build's fault test), so a started finger drives at full duty until the core decides
 * otherwise.
 * Scenario (environment PSF_SIM_SCENARIO):
 *   link     START for channel 0 at tick 10, HEARTBEAT every 20 ticks to tick 290, silence to 449,
 *            HEARTBEAT again every 20 ticks from 450; 600 ticks
 *   silent   no frame at all; 300 ticks
 *   fpscr    as link, but the FPU is not at its reset mode (psf_hal_init fails)
 *   badcal   as link, but channel 2's calibration slope is NaN (psf_hand_init refuses the config)
 *   norec    as link, but the calibration sector is erased (board_sensors_init fails: no record)
 *   badcrc   as link, but one bit of the record changed after its CRC was written (init fails)
 *   overrun  as link, but the work of tick 200 overruns: tick 201 is skipped
 * Output on stdout: "D tick channel duty" whenever a channel's applied output changes, "E tick source
 * event" per EVENT frame, "S tick flags" per STATUS frame (each checked for its length and CRC), then one
 * "SUMMARY key=value ..." line. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "board.h"
#include "calrec.h"
#include "psf_frame.h"

#define N_CH 6u
#define SIM_CODE 200

static uint32_t g_tick;
static uint32_t g_end = 600u;
static uint32_t g_overruns;
static uint32_t g_done;
static uint32_t g_wdog_tick = 0xFFFFFFFFu;
static uint32_t g_first_drive = 0xFFFFFFFFu;
static uint32_t g_last_drive = 0xFFFFFFFFu;
static float g_duty[N_CH];
static float g_logged[N_CH];
static int g_enabled;
static int32_t g_counts[N_CH];
static char g_scenario[16] = "link";
static uint8_t g_rx[64];
static uint32_t g_rx_n;
static uint32_t g_rx_i;
static uint32_t g_bad_frames; /* board -> host frames whose length or CRC is wrong */

static void log_outputs(void)
{
    uint32_t c;
    for (c = 0u; c < N_CH; ++c) {
        const float applied = g_enabled ? g_duty[c] : 0.0f;
        if (applied != g_logged[c]) {
            printf("D %u %u %.9g\n", g_tick, c, (double)applied);
            g_logged[c] = applied;
        }
        if (applied != 0.0f) {
            if (g_first_drive == 0xFFFFFFFFu) {
                g_first_drive = g_tick;
            }
            g_last_drive = g_tick;
        }
    }
}

static void queue_frame(uint8_t cmd, const uint8_t *payload, uint8_t len)
{
    g_rx_n = psf_frame_encode(cmd, payload, len, g_rx);
    g_rx_i = 0u;
}

/* the host's frames for this tick, by scenario */
static void host_frames(void)
{
    static const uint8_t start0[5] = {1u, 0u, 0u, 0u, 0u}; /* PSF_CMD_START for channel 0 */
    if (strcmp(g_scenario, "silent") == 0) {
        return;
    }
    if (g_tick == 10u) {
        queue_frame(PSF_FRAME_FINGERS, start0, 5u);
    } else if (g_tick % 20u == 10u && (g_tick <= 290u || g_tick >= 450u)) {
        queue_frame(PSF_FRAME_HEARTBEAT, 0, 0u);
    }
}

uint32_t board_tick_wait(void)
{
    if (g_tick > 0u) {
        log_outputs(); /* what the previous tick left on the outputs */
    }
    if (g_tick >= g_end) {
        printf("SUMMARY ticks=%u done=%u overruns=%u bad_frames=%u wdog=%d first_drive=%d last_drive=%d\n", g_tick,
               g_done, g_overruns, g_bad_frames, g_wdog_tick == 0xFFFFFFFFu ? -1 : (int)g_wdog_tick,
               g_first_drive == 0xFFFFFFFFu ? -1 : (int)g_first_drive,
               g_last_drive == 0xFFFFFFFFu ? -1 : (int)g_last_drive);
        exit(0);
    }
    if (strcmp(g_scenario, "overrun") == 0 && g_tick == 200u) {
        ++g_overruns; /* tick 200's work ran into 201: board/tick.c skips 201 */
        g_tick += 2u;
    } else {
        ++g_tick;
    }
    host_frames();
    return g_tick;
}

void board_tick_done(void)
{
    ++g_done;
}

uint32_t board_tick_overruns(void)
{
    return g_overruns;
}

static void read_scenario(void)
{
    const char *s = getenv("PSF_SIM_SCENARIO");
    if (s != NULL && strlen(s) < sizeof g_scenario) {
        strcpy(g_scenario, s);
    }
}

void board_tick_start(void)
{
    read_scenario();
    g_end = strcmp(g_scenario, "silent") == 0 ? 300u : 600u;
}

void board_watchdog_start(void)
{
    g_wdog_tick = g_tick;
}

void board_systick_isr(void)
{
}

bool board_fpscr_at_reset(void)
{
    return strcmp(g_scenario, "fpscr") != 0;
}

void board_pwm_init(void)
{
    board_pwm_off();
}

void board_pwm_off(void)
{
    uint32_t c;
    g_enabled = 0;
    for (c = 0u; c < N_CH; ++c) {
        g_duty[c] = 0.0f;
    }
}

void board_pwm_write(uint32_t channel, float duty)
{
    if (channel >= N_CH) {
        return;
    }
    g_duty[channel] = duty;
    g_enabled = 1;
    g_counts[channel] += duty >= 0.5f ? 5 : duty <= -0.5f ? -5 : 0;
}

int32_t board_adc_read(uint32_t channel)
{
    return SIM_CODE + (int32_t)((g_tick * 7u + channel) % 3u) - 1;
}

int32_t board_encoder_read(uint32_t channel)
{
    return channel < N_CH ? g_counts[channel] : 0;
}

static calrec_t g_cal;

static void put_u32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)(v & 0xFFu);
    p[1] = (uint8_t)((v >> 8) & 0xFFu);
    p[2] = (uint8_t)((v >> 16) & 0xFFu);
    p[3] = (uint8_t)(v >> 24);
}

static void put_f32(uint8_t *p, float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    put_u32(p, u);
}

/* the flash sector as the board would hold it: the nominal record (norec: erased; badcrc: one bit of a
 * slope flipped after the CRC was computed), read through board/calrec.c as board/sensors.c does */
int board_sensors_init(void)
{
    uint8_t sector[CALREC_BYTES];
    uint32_t i;
    read_scenario(); /* psf_hal_init calls this before board_tick_start */
    put_u32(sector, CALREC_MAGIC);
    sector[4] = (uint8_t)CALREC_VERSION;
    sector[5] = 0u;
    sector[6] = (uint8_t)CALREC_BYTES;
    sector[7] = 0u;
    for (i = 0u; i < CALREC_CHANNELS; ++i) {
        put_f32(&sector[8u + 4u * i], 0.066f);
        put_f32(&sector[28u + 4u * i], -1.0f);
    }
    put_f32(&sector[48], 4.5e-6f);
    put_u32(&sector[52], calrec_crc32(sector, CALREC_BYTES - 4u));
    if (strcmp(g_scenario, "norec") == 0) {
        memset(sector, 0xFF, sizeof sector);
    } else if (strcmp(g_scenario, "badcrc") == 0) {
        sector[9] ^= 0x01u;
    }
    return calrec_parse(sector, &g_cal) == CALREC_OK ? 0 : 1;
}

void board_sensors_sample(void)
{
}

void board_sensors_poll(void)
{
}

uint32_t board_encoder_errors(uint32_t channel)
{
    (void)channel;
    return 0u;
}

void board_gpio1_hi_isr(void)
{
}

int board_clocks_init(void)
{
    return 0;
}

void board_calibration(uint32_t channel, float *slope, float *intercept)
{
    const uint32_t c = channel < CALREC_CHANNELS ? channel : 0u;
    *slope = strcmp(g_scenario, "badcal") == 0 && channel == 2u ? nanf("") : g_cal.slope[c];
    *intercept = g_cal.intercept[c];
}

float board_metres_per_count(void)
{
    return g_cal.metres_per_count;
}

void board_link_init(void)
{
    g_rx_n = g_rx_i = 0u;
}

bool board_link_getc(uint8_t *b)
{
    if (g_rx_i >= g_rx_n) {
        return false;
    }
    *b = g_rx[g_rx_i++];
    return true;
}

bool board_link_send(const uint8_t *data, uint32_t n)
{
    /* one call is one whole frame (hal.c encodes and sends frame by frame): check it as the host would */
    if (n < PSF_FRAME_OVERHEAD || data[0] != PSF_FRAME_SYNC0 || data[1] != PSF_FRAME_SYNC1 ||
        n != PSF_FRAME_OVERHEAD + data[3] || psf_crc8(0u, &data[2], n - 3u) != data[n - 1u]) {
        ++g_bad_frames;
        return true;
    }
    if (n >= PSF_FRAME_OVERHEAD && data[2] == PSF_FRAME_EVENT) {
        printf("E %u %u %u\n", (unsigned)data[4] | (unsigned)data[5] << 8 | (unsigned)data[6] << 16 |
               (unsigned)data[7] << 24, (unsigned)data[8], (unsigned)data[9]);
    } else if (n >= PSF_FRAME_OVERHEAD && data[2] == PSF_FRAME_STATUS) {
        printf("S %u %u\n", g_tick, (unsigned)data[4 + 13]);
    }
    return true;
}

void board_lpuart6_isr(void)
{
}
