/* Host command frame parser, encoder and link watchdog (format in include/psf_frame.h).
 * Hardware-free and libc-free: the board image (board/link.c) and the host tests (ctypes) build this file
 * alike. No global state: the caller owns the parser and the link record. */
#include "psf_frame.h"

#include "psf_fw.h"

enum { ST_SYNC0 = 0, ST_SYNC1, ST_CMD, ST_LEN, ST_PAYLOAD, ST_CRC };

uint8_t psf_crc8(uint8_t crc, const uint8_t *data, uint32_t n)
{
    uint32_t i;
    uint32_t b;
    for (i = 0u; i < n; ++i) {
        crc = (uint8_t)(crc ^ data[i]);
        for (b = 0u; b < 8u; ++b) {
            /* MSB first, polynomial 0x07 (x^8 + x^2 + x + 1) */
            crc = (uint8_t)((crc & 0x80u) != 0u ? (uint8_t)((uint32_t)crc << 1) ^ 0x07u : (uint32_t)crc << 1);
        }
    }
    return crc;
}

void psf_frame_parser_init(psf_frame_parser_t *p)
{
    uint32_t i;
    p->stage = ST_SYNC0;
    p->got = 0u;
    p->crc = 0u;
    p->cur.cmd = 0u;
    p->cur.len = 0u;
    for (i = 0u; i < PSF_FRAME_MAX_PAYLOAD; ++i) {
        p->cur.payload[i] = 0u;
    }
    p->n_ok = 0u;
    p->n_rejected = 0u;
}

int32_t psf_frame_payload_len(uint8_t cmd)
{
    switch (cmd) {
    case PSF_FRAME_FINGERS:
        return PSF_N_FINGERS;
    case PSF_FRAME_CMC:
        return 5;
    case PSF_FRAME_HAND:
        return 1;
    case PSF_FRAME_HEARTBEAT:
        return 0;
    default:
        return -1;
    }
}

/* Value ranges of a frame whose length is already the command's. A value outside an enum's range must
 * never reach the core: arm-none-eabi uses the AAPCS's variable-size enums (psf_command_t is one byte on
 * the target, four on x86-64), so the conversion of e.g. 0x104 gives STOP on the Teensy and no command on
 * the host; found when a misaligned trace made the QEMU and host runs differ (qemu/, test_board_image). */
static bool payload_valid(const psf_frame_t *f)
{
    uint32_t i;
    switch (f->cmd) {
    case PSF_FRAME_FINGERS:
        for (i = 0u; i < (uint32_t)PSF_N_FINGERS; ++i) {
            if (f->payload[i] > (uint8_t)PSF_CMD_STOP) {
                return false;
            }
        }
        return true;
    case PSF_FRAME_CMC:
        return f->payload[0] <= 1u;
    case PSF_FRAME_HAND:
        return f->payload[0] <= (uint8_t)PSF_HCMD_STOP;
    default:
        return true;
    }
}

static void restart(psf_frame_parser_t *p, uint8_t byte)
{
    uint32_t i;
    /* an error's last byte may itself be the first sync byte of the next frame */
    p->stage = byte == PSF_FRAME_SYNC0 ? (uint8_t)ST_SYNC1 : (uint8_t)ST_SYNC0;
    p->got = 0u;
    for (i = 0u; i < PSF_FRAME_MAX_PAYLOAD; ++i) {
        p->cur.payload[i] = 0u;
    }
}

psf_frame_status_t psf_frame_feed(psf_frame_parser_t *p, uint8_t byte, psf_frame_t *out)
{
    int32_t want;
    uint32_t i;
    switch (p->stage) {
    case ST_SYNC0:
        if (byte == PSF_FRAME_SYNC0) {
            p->stage = ST_SYNC1;
        }
        return PSF_FRAME_PENDING;
    case ST_SYNC1:
        /* A5 A5 5A: the second A5 may start the frame */
        p->stage = byte == PSF_FRAME_SYNC1 ? (uint8_t)ST_CMD : byte == PSF_FRAME_SYNC0 ? (uint8_t)ST_SYNC1
                                                                                       : (uint8_t)ST_SYNC0;
        return PSF_FRAME_PENDING;
    case ST_CMD:
        p->cur.cmd = byte;
        p->crc = psf_crc8(0u, &byte, 1u);
        p->stage = ST_LEN;
        return PSF_FRAME_PENDING;
    case ST_LEN:
        want = psf_frame_payload_len(p->cur.cmd);
        if (want < 0 || (uint32_t)byte != (uint32_t)want || byte > PSF_FRAME_MAX_PAYLOAD) {
            ++p->n_rejected;
            restart(p, byte);
            return PSF_FRAME_BAD_LEN;
        }
        p->cur.len = byte;
        p->crc = psf_crc8(p->crc, &byte, 1u);
        p->got = 0u;
        p->stage = byte == 0u ? (uint8_t)ST_CRC : (uint8_t)ST_PAYLOAD;
        return PSF_FRAME_PENDING;
    case ST_PAYLOAD:
        p->cur.payload[p->got] = byte;
        ++p->got;
        p->crc = psf_crc8(p->crc, &byte, 1u);
        if (p->got == p->cur.len) {
            p->stage = ST_CRC;
        }
        return PSF_FRAME_PENDING;
    default: /* ST_CRC */
        if (byte != p->crc) {
            ++p->n_rejected;
            restart(p, byte);
            return PSF_FRAME_BAD_CRC;
        }
        if (!payload_valid(&p->cur)) {
            ++p->n_rejected;
            restart(p, byte);
            return PSF_FRAME_BAD_VALUE;
        }
        out->cmd = p->cur.cmd;
        out->len = p->cur.len;
        for (i = 0u; i < PSF_FRAME_MAX_PAYLOAD; ++i) {
            out->payload[i] = p->cur.payload[i];
        }
        ++p->n_ok;
        /* a valid frame's CRC byte is never taken as a sync byte: the next frame starts afresh */
        restart(p, 0u);
        return PSF_FRAME_OK;
    }
}

uint32_t psf_frame_encode(uint8_t cmd, const uint8_t *payload, uint8_t len, uint8_t *buf)
{
    uint32_t i;
    if (len > PSF_FRAME_MAX_PAYLOAD) {
        return 0u;
    }
    buf[0] = PSF_FRAME_SYNC0;
    buf[1] = PSF_FRAME_SYNC1;
    buf[2] = cmd;
    buf[3] = len;
    for (i = 0u; i < len; ++i) {
        buf[4u + i] = payload[i];
    }
    buf[4u + len] = psf_crc8(0u, &buf[2], 2u + (uint32_t)len);
    return PSF_FRAME_OVERHEAD + (uint32_t)len;
}

void psf_link_init(psf_link_t *l)
{
    l->seen = false;
    l->last_frame = 0u;
}

void psf_link_frame(psf_link_t *l, uint32_t now)
{
    l->seen = true;
    l->last_frame = now;
}

bool psf_link_outputs_allowed(const psf_link_t *l, uint32_t now)
{
    /* unsigned difference: correct across the 2^32 wrap of the tick counter */
    return l->seen && (uint32_t)(now - l->last_frame) < PSF_LINK_TIMEOUT_TICKS;
}
