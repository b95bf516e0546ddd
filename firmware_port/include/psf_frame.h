/* Host command frame of the hand board (Teensy 4.1, LPUART6 at 1 Mbaud, 8N1) and the link watchdog.
 * Hardware-free: src/psf_frame.c is built for the host tests and into the board image alike.
 *
 * Frame (every multi-byte field little endian):
 *
 *     offset  size  field
 *     0       1     sync 0xA5
 *     1       1     sync 0x5A
 *     2       1     command (psf_frame_cmd_t)
 *     3       1     payload length n, 0 .. PSF_FRAME_MAX_PAYLOAD
 *     4       n     payload
 *     4 + n   1     CRC-8 over bytes 2 .. 3 + n (command, length, payload)
 *
 * CRC-8: polynomial x^8 + x^2 + x + 1 (0x07), initial value 0, no reflection, no final xor
 * (CRC-8/SMBUS; check value over the ASCII digits "123456789" is 0xF4). Two sync bytes plus a length that
 * the command fixes keep a resynchronising parser from accepting a frame that starts inside a payload
 * unless the CRC also matches (probability 1/256 per false start, and the command's length must agree).
 *
 * Host -> board commands and their payloads:
 *     0x01 FINGERS   5 bytes   psf_command_t for channels 0..4 (0 NONE, 1 START, 2 PRELOAD, 3 OPEN, 4 STOP)
 *     0x02 CMC       5 bytes   enable (0 or 1), int32 target [encoder counts]
 *     0x03 HAND      1 byte    psf_hand_command_t (0..5): the grasp layer drives the hand from now on
 *     0x04 HEARTBEAT 0 bytes   keeps the link alive, commands nothing
 * Board -> host:
 *     0x81 STATUS    16 bytes  uint32 tick, uint32 overruns, 5 x uint8 finger state, uint8 flags
 *                              (PSF_STATUS_*), uint8 phase (grasp mode, else 0), uint8 rejected frames (mod 256)
 *     0x82 EVENT     6 bytes   uint32 tick, uint8 source, uint8 event: source 0..4 a finger's psf_event_t,
 *                              0x80 | arg a hand-layer psf_hand_event_t (arg 0x7F: the event has none)
 *
 * Link timeout: a board that has had no valid host frame for PSF_LINK_TIMEOUT_TICKS ticks turns every PWM
 * output off and stops the fingers (see psf_link_outputs_allowed). 100 ms is five periods of the host's
 * default 50 Hz control rate (DESIGN.md "Two rates"): four frames in a row may be lost without stopping the
 * hand, and a host that died stops the motors within 100 ms plus the 50-tick fault bound of the core.
 */
#ifndef PSF_FRAME_H
#define PSF_FRAME_H

#include <stdbool.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define PSF_FRAME_SYNC0 0xA5u
#define PSF_FRAME_SYNC1 0x5Au
#define PSF_FRAME_MAX_PAYLOAD 16u
#define PSF_FRAME_OVERHEAD 5u /* 2 sync + command + length + CRC */
#define PSF_FRAME_MAX_BYTES (PSF_FRAME_MAX_PAYLOAD + PSF_FRAME_OVERHEAD)
#define PSF_LINK_TIMEOUT_TICKS 100u /* [ticks of 1 ms]: 5 host periods at 50 Hz */

typedef enum {
    PSF_FRAME_FINGERS = 0x01,
    PSF_FRAME_CMC = 0x02,
    PSF_FRAME_HAND = 0x03,
    PSF_FRAME_HEARTBEAT = 0x04,
    PSF_FRAME_STATUS = 0x81,
    PSF_FRAME_EVENT = 0x82
} psf_frame_cmd_t;

/* STATUS flags */
#define PSF_STATUS_LINK_OK 0x01u    /* a valid frame arrived within the timeout */
#define PSF_STATUS_INIT_FAULT 0x02u /* the core's configuration was refused: outputs stay off */
#define PSF_STATUS_GRASP_MODE 0x04u /* the hand is driven by HAND commands */

/* A decoded frame: command and payload exactly as received (payload bytes beyond len are zero). */
typedef struct {
    uint8_t cmd;
    uint8_t len;
    uint8_t payload[PSF_FRAME_MAX_PAYLOAD];
} psf_frame_t;

/* Why psf_frame_feed gave no frame. */
typedef enum {
    PSF_FRAME_PENDING = 0,  /* byte consumed, frame not complete */
    PSF_FRAME_OK = 1,       /* *out holds a valid frame */
    PSF_FRAME_BAD_CRC = 2,  /* complete frame with a wrong CRC: dropped */
    PSF_FRAME_BAD_LEN = 3,  /* length not the command's, or over PSF_FRAME_MAX_PAYLOAD: dropped */
    PSF_FRAME_BAD_VALUE = 4 /* CRC right but a payload value out of range (e.g. command 7): dropped */
} psf_frame_status_t;

/* Byte-wise parser: no buffering beyond one frame, resynchronises on the next sync pair after an error. */
typedef struct {
    uint8_t stage; /* 0 sync0, 1 sync1, 2 cmd, 3 len, 4 payload, 5 crc */
    uint8_t got;   /* payload bytes so far */
    uint8_t crc;
    psf_frame_t cur;
    uint32_t n_ok;
    uint32_t n_rejected; /* BAD_CRC + BAD_LEN + BAD_VALUE */
} psf_frame_parser_t;

/* CRC-8/SMBUS of n bytes, continuing from crc (start with 0). */
uint8_t psf_crc8(uint8_t crc, const uint8_t *data, uint32_t n);
void psf_frame_parser_init(psf_frame_parser_t *p);
/* Feeds one received byte; on PSF_FRAME_OK *out is the frame (validated: length and value ranges). */
psf_frame_status_t psf_frame_feed(psf_frame_parser_t *p, uint8_t byte, psf_frame_t *out);
/* Payload length the command requires; -1 for a command the board does not accept from the host. */
int32_t psf_frame_payload_len(uint8_t cmd);
/* Writes a frame into buf (at least PSF_FRAME_OVERHEAD + len bytes); returns the byte count, 0 if len is
 * over PSF_FRAME_MAX_PAYLOAD. */
uint32_t psf_frame_encode(uint8_t cmd, const uint8_t *payload, uint8_t len, uint8_t *buf);

/* Link watchdog on the tick counter (modular uint32 differences: a tick wrap is not a timeout). */
typedef struct {
    bool seen;           /* a valid frame has arrived since reset */
    uint32_t last_frame; /* tick of the last valid frame */
} psf_link_t;

void psf_link_init(psf_link_t *l);
/* A valid frame arrived at tick now. */
void psf_link_frame(psf_link_t *l, uint32_t now);
/* May the board drive motors at tick now? False before the first valid frame and once
 * now - last_frame >= PSF_LINK_TIMEOUT_TICKS. */
bool psf_link_outputs_allowed(const psf_link_t *l, uint32_t now);

#ifdef __cplusplus
}
#endif
#endif
