/* LPI2C master registers and bits (i.MX RT1060 Reference Manual rev. 3, ch. 47 "LPI2C"; cross-checked
 * against PJRC's teensy4/imxrt.h and WireIMXRT.cpp). Offsets only, no addresses: the transaction
 * scheduler (board/ads1015.c) reaches them through an lpi2c_io_t, so that the tests run it over a model of
 * the peripheral. */
#ifndef BOARD_LPI2C_H
#define BOARD_LPI2C_H

#include <stdint.h>

#define LPI2C_MCR 0x10u
#define LPI2C_MSR 0x14u
#define LPI2C_MIER 0x18u
#define LPI2C_MCFGR0 0x20u
#define LPI2C_MCFGR1 0x24u
#define LPI2C_MCFGR2 0x28u
#define LPI2C_MCFGR3 0x2Cu
#define LPI2C_MCCR0 0x48u
#define LPI2C_MCCR1 0x50u
#define LPI2C_MFCR 0x58u
#define LPI2C_MFSR 0x5Cu
#define LPI2C_MTDR 0x60u
#define LPI2C_MRDR 0x70u

#define LPI2C_MCR_MEN (1u << 0)
#define LPI2C_MCR_RST (1u << 1)
#define LPI2C_MCR_RTF (1u << 8) /* reset (empty) the transmit FIFO */
#define LPI2C_MCR_RRF (1u << 9) /* reset the receive FIFO */

#define LPI2C_MSR_TDF (1u << 0)
#define LPI2C_MSR_RDF (1u << 1)
#define LPI2C_MSR_EPF (1u << 8)  /* end of packet (w1c) */
#define LPI2C_MSR_SDF (1u << 9)  /* STOP detected (w1c) */
#define LPI2C_MSR_NDF (1u << 10) /* NACK detected (w1c) */
#define LPI2C_MSR_ALF (1u << 11) /* arbitration lost (w1c) */
#define LPI2C_MSR_FEF (1u << 12) /* FIFO error: a command without START (w1c) */
#define LPI2C_MSR_PLTF (1u << 13) /* pin low timeout: SCL or SDA held low (w1c) */
#define LPI2C_MSR_W1C 0x00007F00u
#define LPI2C_MSR_ERRORS (LPI2C_MSR_NDF | LPI2C_MSR_ALF | LPI2C_MSR_FEF | LPI2C_MSR_PLTF)
#define LPI2C_MSR_MBF (1u << 24) /* master busy */
#define LPI2C_MSR_BBF (1u << 25) /* bus busy */

#define LPI2C_MFSR_TXCOUNT(v) ((v) & 0x7u)
#define LPI2C_MFSR_RXCOUNT(v) (((v) >> 16) & 0x7u)
#define LPI2C_TX_FIFO 4u /* words, RT1062 (PARAM MTXFIFO = 2) */

#define LPI2C_MRDR_RXEMPTY (1u << 14)

/* MTDR commands (bits 10:8) */
#define LPI2C_CMD_TX (0u << 8)    /* transmit DATA */
#define LPI2C_CMD_RX (1u << 8)    /* receive DATA + 1 bytes */
#define LPI2C_CMD_STOP (2u << 8)  /* generate STOP */
#define LPI2C_CMD_START (4u << 8) /* (repeated) START, then transmit the address byte in DATA */

#define LPI2C_MCCR0_CLKLO(n) ((uint32_t)(n) & 0x3Fu)
#define LPI2C_MCCR0_CLKHI(n) (((uint32_t)(n) & 0x3Fu) << 8)
#define LPI2C_MCCR0_SETHOLD(n) (((uint32_t)(n) & 0x3Fu) << 16)
#define LPI2C_MCCR0_DATAVD(n) (((uint32_t)(n) & 0x3Fu) << 24)
#define LPI2C_MCFGR1_PRESCALE(n) ((uint32_t)(n) & 0x7u)
#define LPI2C_MCFGR2_BUSIDLE(n) ((uint32_t)(n) & 0xFFFu)
#define LPI2C_MCFGR2_FILTSCL(n) (((uint32_t)(n) & 0xFu) << 16)
#define LPI2C_MCFGR2_FILTSDA(n) (((uint32_t)(n) & 0xFu) << 24)
#define LPI2C_MCFGR3_PINLOW(n) (((uint32_t)(n) & 0xFFFu) << 8)

/* register access: the target's is a volatile load/store at base + offset (board/sensors.c) */
typedef struct {
    uint32_t (*rd)(void *ctx, uint32_t off);
    void (*wr)(void *ctx, uint32_t off, uint32_t value);
    void *ctx;
} lpi2c_io_t;

#endif
