/* Quadrature decoding by a state table, for the encoder channels counted in GPIO edge interrupts
 * (board/sensors.c). Hardware-free: the tests build it on the host (tests/test_board_drivers.py).
 *
 * A channel's state is its last (A, B) pair as a 2-bit number s = 2 A + B. On every edge interrupt the
 * new pair s' is read and QUAD_TABLE[4 s + s'] added to the count: +1 / -1 for the four transitions of
 * each direction (Gray code 00 -> 01 -> 11 -> 10 -> 00 is +1), 0 for no change (the interrupt of the other
 * channel's edge, or a bounce that came back), and an illegal step (both lines changed: an edge was
 * missed, or noise) adds nothing and is counted in `errors`. Counting every edge of both lines gives the
 * 12 counts per motor revolution of hand_urdf.params.MotorParams.encoder_cpr. */
#ifndef BOARD_QUAD_H
#define BOARD_QUAD_H

#include <stdint.h>

typedef struct {
    int32_t count;   /* accumulated counts (wraps modulo 2^32 as the core's counts do) */
    uint32_t errors; /* illegal transitions (both lines changed between two samples) */
    uint8_t state;   /* last (A << 1) | B */
} quad_t;

/* start from the lines' present levels, count 0 */
void quad_init(quad_t *q, uint32_t a, uint32_t b);
/* one sample of the lines (a, b: 0 or nonzero); returns the step applied (-1, 0, +1) */
int32_t quad_sample(quad_t *q, uint32_t a, uint32_t b);

#endif
