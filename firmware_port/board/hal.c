/* psf_hal.h for the Teensy 4.1 hand board: the host protocol (frames of psf_frame.h, the link timeout,
 * latched commands, STATUS and EVENT reports) over the board files' interface (board.h). Hardware-free:
 * every register access is in the board files, so the tests build this file with board/sim_board.c. */
#include <stdbool.h>
#include <stdint.h>

#include "board.h"
#include "psf_frame.h"
#include "psf_hal.h"

#define STATUS_PERIOD 10u /* ticks between STATUS frames: 100 Hz, twice the host's 50 Hz control rate */

static psf_frame_parser_t g_parser;
static psf_link_t g_link;
static psf_command_t g_cmd[PSF_N_FINGERS];
static bool g_cmc_enable;
static int32_t g_cmc_target;
static bool g_grasp_mode;
static psf_hand_command_t g_hcmd;
static bool g_init_fault;
static bool g_live;

int psf_hal_init(void)
{
    uint32_t i;
    int clocks;
    int sensors;
    board_pwm_init(); /* first: every output driven off before anything else can fail */
    psf_frame_parser_init(&g_parser);
    psf_link_init(&g_link);
    for (i = 0u; i < (uint32_t)PSF_N_FINGERS; ++i) {
        g_cmd[i] = PSF_CMD_NONE;
    }
    g_cmc_enable = false;
    g_cmc_target = 0;
    g_grasp_mode = false;
    g_hcmd = PSF_HCMD_NONE;
    g_init_fault = false;
    g_live = false;
    board_link_init();
    clocks = board_clocks_init();
    /* after the clocks (its waits count core cycles), before the tick (the first tick takes its round);
     * not attempted on wrong clocks */
    sensors = clocks == 0 ? board_sensors_init() : 1;
    board_tick_start(); /* also on a failure: the init-fault loop ticks to report INIT_FAULT to the host */
    if (clocks != 0) {
        return 2;
    }
    if (sensors != 0) {
        return 3; /* no or a corrupt calibration record, or an ADS1015 that does not answer */
    }
    return board_fpscr_at_reset() ? 0 : 1;
}

void psf_hal_watchdog_start(void)
{
    board_watchdog_start();
}

void psf_hal_outputs_off(void)
{
    board_pwm_off();
}

uint32_t psf_hal_wait_tick(void)
{
    return board_tick_wait();
}

void psf_hal_tick_done(void)
{
    board_tick_done();
}

uint32_t psf_hal_overruns(void)
{
    return board_tick_overruns();
}

static int32_t rd_i32(const uint8_t *p)
{
    const uint32_t u = (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
    return (int32_t)u; /* two's complement on every target gcc supports */
}

static void latch(const psf_frame_t *f)
{
    uint32_t i;
    switch (f->cmd) {
    case PSF_FRAME_FINGERS:
        for (i = 0u; i < (uint32_t)PSF_N_FINGERS; ++i) {
            g_cmd[i] = (psf_command_t)f->payload[i];
        }
        break;
    case PSF_FRAME_CMC:
        g_cmc_enable = f->payload[0] != 0u;
        g_cmc_target = rd_i32(&f->payload[1]);
        break;
    case PSF_FRAME_HAND:
        g_grasp_mode = true;
        g_hcmd = (psf_hand_command_t)f->payload[0];
        break;
    default: /* HEARTBEAT: only the timeout */
        break;
    }
}

bool psf_hal_link_poll(uint32_t tick)
{
    uint8_t b;
    psf_frame_t f;
    while (board_link_getc(&b)) {
        if (psf_frame_feed(&g_parser, b, &f) == PSF_FRAME_OK) {
            psf_link_frame(&g_link, tick);
            latch(&f);
        }
    }
    g_live = psf_link_outputs_allowed(&g_link, tick);
    if (!g_live) {
        g_cmc_enable = false; /* a CMC target is not held across a lost link */
    }
    return g_live;
}

int32_t psf_hal_read_adc(uint32_t channel)
{
    return board_adc_read(channel);
}

int32_t psf_hal_read_encoder(uint32_t channel)
{
    return board_encoder_read(channel);
}

void psf_hal_write_pwm(uint32_t channel, float duty)
{
    board_pwm_write(channel, duty);
}

void psf_hal_calibration(uint32_t channel, float *slope, float *intercept)
{
    board_calibration(channel, slope, intercept);
}

float psf_hal_metres_per_count(void)
{
    return board_metres_per_count();
}

psf_command_t psf_hal_host_command(uint32_t channel)
{
    psf_command_t c;
    if (channel >= (uint32_t)PSF_N_FINGERS) {
        return PSF_CMD_NONE;
    }
    c = g_cmd[channel];
    g_cmd[channel] = PSF_CMD_NONE;
    return c;
}

bool psf_hal_cmc_target(int32_t *target_counts)
{
    *target_counts = g_cmc_target;
    return g_cmc_enable;
}

bool psf_hal_hand_command(psf_hand_command_t *command)
{
    *command = g_hcmd;
    g_hcmd = PSF_HCMD_NONE;
    return g_grasp_mode;
}

static void put_u32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)(v & 0xFFu);
    p[1] = (uint8_t)((v >> 8) & 0xFFu);
    p[2] = (uint8_t)((v >> 16) & 0xFFu);
    p[3] = (uint8_t)(v >> 24);
}

static void send_event(uint32_t tick, uint8_t source, uint8_t event)
{
    uint8_t pl[6];
    uint8_t buf[PSF_FRAME_MAX_BYTES];
    put_u32(pl, tick);
    pl[4] = source;
    pl[5] = event;
    (void)board_link_send(buf, psf_frame_encode(PSF_FRAME_EVENT, pl, 6u, buf));
}

static void send_status(uint32_t tick, const psf_hand_out_t *out, uint8_t phase)
{
    uint8_t pl[16];
    uint8_t buf[PSF_FRAME_MAX_BYTES];
    uint32_t i;
    put_u32(pl, tick);
    put_u32(&pl[4], board_tick_overruns());
    for (i = 0u; i < (uint32_t)PSF_N_FINGERS; ++i) {
        pl[8u + i] = out != 0 ? (uint8_t)out->finger[i].state : (uint8_t)PSF_IDLE;
    }
    pl[13] = (uint8_t)((g_live ? PSF_STATUS_LINK_OK : 0u) | (g_init_fault ? PSF_STATUS_INIT_FAULT : 0u) |
                       (g_grasp_mode ? PSF_STATUS_GRASP_MODE : 0u));
    pl[14] = phase;
    pl[15] = (uint8_t)(g_parser.n_rejected & 0xFFu);
    (void)board_link_send(buf, psf_frame_encode(PSF_FRAME_STATUS, pl, 16u, buf));
}

static void report_fingers(uint32_t tick, const psf_hand_out_t *out)
{
    uint32_t c;
    uint32_t j;
    for (c = 0u; c < (uint32_t)PSF_N_FINGERS; ++c) {
        for (j = 0u; j < out->finger[c].n_events; ++j) {
            send_event(tick, (uint8_t)c, (uint8_t)out->finger[c].events[j].event);
        }
    }
}

void psf_hal_report(uint32_t tick, const psf_hand_out_t *out)
{
    report_fingers(tick, out);
    if (tick % STATUS_PERIOD == 0u) {
        send_status(tick, out, 0u);
    }
}

void psf_hal_report_grasp(uint32_t tick, const psf_grasp_out_t *out)
{
    uint32_t j;
    report_fingers(tick, &out->hand);
    for (j = 0u; j < out->n_events; ++j) {
        const int32_t arg = out->events[j].arg;
        const uint8_t src = (uint8_t)(0x80u | (arg >= 0 && arg < 0x7F ? (uint32_t)arg : 0x7Fu));
        send_event(tick, src, (uint8_t)out->events[j].event);
    }
    if (tick % STATUS_PERIOD == 0u) {
        send_status(tick, &out->hand, (uint8_t)out->phase);
    }
}

void psf_hal_report_init_fault(uint32_t tick)
{
    g_init_fault = true;
    if (tick % STATUS_PERIOD == 0u) {
        send_status(tick, 0, 0u);
    }
}
