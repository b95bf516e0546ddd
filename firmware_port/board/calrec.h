/* The board's calibration record: eq. (3)'s per-channel slope and intercept (T = slope * code +
 * intercept, N per ADC code and N) of the five PSF channels and the tendon excursion per encoder count
 * (m), stored in its own 4 KB flash sector (section .calib of board/teensy41.ld, CALREC_ADDR) and read once
 * by psf_hal_init. Hardware-free: the tests build it on the host (tests/test_board_drivers.py).
 *
 * Layout (little-endian, 4-byte fields, CALREC_BYTES = 56):
 *   0   uint32  magic    CALREC_MAGIC, "PSFC" in memory order
 *   4   uint16  version  CALREC_VERSION
 *   6   uint16  length   CALREC_BYTES (the whole record, CRC included)
 *   8   float32 slope[5]       N per code, > 0 (a film potentiometer's code rises with the tension)
 *   28  float32 intercept[5]   N, finite
 *   48  float32 metres_per_count  m per encoder count, > 0 and finite
 *   52  uint32  crc      CRC-32 (IEEE 802.3, reflected, the zlib/PNG one) of bytes 0..51
 * Erased flash (all 0xFF) has no magic: a board that was never calibrated has no record. Any check that
 * fails is an init failure: the board never drives (board/main.c, the init-fault path). */
#ifndef BOARD_CALREC_H
#define BOARD_CALREC_H

#include <stdint.h>

#define CALREC_MAGIC 0x43465350u /* 'P' 'S' 'F' 'C' */
#define CALREC_VERSION 1u
#define CALREC_CHANNELS 5u
#define CALREC_BYTES 56u
#define CALREC_ADDR 0x607BF000u /* the last 4 KB sector below the Teensy's EEPROM / recovery area */

typedef struct {
    float slope[CALREC_CHANNELS];
    float intercept[CALREC_CHANNELS];
    float metres_per_count;
} calrec_t;

typedef enum {
    CALREC_OK = 0,
    CALREC_MISSING = 1,     /* no magic (erased or never written) */
    CALREC_BAD_VERSION = 2, /* a record of another layout */
    CALREC_BAD_LENGTH = 3,
    CALREC_BAD_CRC = 4,
    CALREC_BAD_VALUE = 5    /* a slope <= 0, a non-finite value, metres_per_count <= 0 */
} calrec_status_t;

/* CRC-32 (poly 0xEDB88320 reflected, init and final xor 0xFFFFFFFF) of n bytes */
uint32_t calrec_crc32(const uint8_t *data, uint32_t n);
/* checks and decodes the CALREC_BYTES at p into *out (untouched unless CALREC_OK) */
calrec_status_t calrec_parse(const uint8_t *p, calrec_t *out);

#endif
