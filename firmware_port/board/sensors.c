/* Sensor inputs of the Teensy 4.1 hand board and the channels' calibration.
 *
 * Not written yet (the image links, but a board flashed with it cannot grasp): the ADS1015 driver (LPI2C)
 * and the six quadrature decoders (ENC1..4 + two QuadTimer channels through the XBAR). Until they exist
 * board_adc_read returns PSF_HAL_ADC_FAIL (-1), the HAL's failed-read value, outside the core's valid
 * window [adc_min_valid, adc_max_valid]: a finger that is started faults at once (FAULT_ADC_RANGE, motor
 * off), so a missing sensor driver can never drive a motor. The calibration is the simulator's nominal one
 * until the board's non-volatile storage is written. */
#include <stdint.h>

#include "board.h"
#include "psf_hal.h"

/* nominal eq. (3) calibration and excursion per encoder count of the simulated hand (the values the parity
 * traces in tests/golden were recorded with) */
#define CAL_SLOPE 0.066f
#define CAL_INTERCEPT (-1.0f)
#define METRES_PER_COUNT 4.5e-6f

int32_t board_adc_read(uint32_t channel)
{
    (void)channel;
    return PSF_HAL_ADC_FAIL;
}

int32_t board_encoder_read(uint32_t channel)
{
    (void)channel;
    return 0;
}

void board_calibration(uint32_t channel, float *slope, float *intercept)
{
    (void)channel;
    *slope = CAL_SLOPE;
    *intercept = CAL_INTERCEPT;
}

float board_metres_per_count(void)
{
    return METRES_PER_COUNT;
}
