/* Quadrature state-table decoder (quad.h). */
#include "quad.h"

#define ILLEGAL 2 /* marker: both lines changed */

/* index 4 * old + new, states s = 2 A + B; forward sequence 0 -> 1 -> 3 -> 2 -> 0 */
static const int8_t QUAD_TABLE[16] = {
    0, +1, -1, ILLEGAL, /* from 00 */
    -1, 0, ILLEGAL, +1, /* from 01 */
    +1, ILLEGAL, 0, -1, /* from 10 */
    ILLEGAL, -1, +1, 0, /* from 11 */
};

void quad_init(quad_t *q, uint32_t a, uint32_t b)
{
    q->count = 0;
    q->errors = 0u;
    q->state = (uint8_t)(((a != 0u) ? 2u : 0u) | ((b != 0u) ? 1u : 0u));
}

int32_t quad_sample(quad_t *q, uint32_t a, uint32_t b)
{
    const uint8_t s = (uint8_t)(((a != 0u) ? 2u : 0u) | ((b != 0u) ? 1u : 0u));
    const int8_t step = QUAD_TABLE[(uint32_t)q->state * 4u + s];
    q->state = s;
    if (step == ILLEGAL) {
        ++q->errors;
        return 0;
    }
    /* unsigned add: the count wraps modulo 2^32 instead of overflowing a signed int */
    q->count = (int32_t)((uint32_t)q->count + (uint32_t)(int32_t)step);
    return step;
}
