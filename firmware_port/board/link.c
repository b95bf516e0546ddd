/* Host link byte transport: LPUART6 (Teensy pins 0 RX / 1 TX, "Serial1") at 1 Mbaud 8N1, with receive
 * and transmit rings filled and drained by its interrupt. Framing, CRC and the link timeout are not here
 * but in the hardware-free src/psf_frame.c.
 *
 * Baud (RM rev. 3, 49.3.1.1): UART root 24 MHz (oscillator, PODF 1) / (OSR + 1 = 12) / SBR 2 = 1 000 000
 * baud exactly. That is 100 bytes per 1 ms tick: a 21-byte STATUS frame every 10 ticks and a few 11-byte
 * EVENT frames use a small part of it, and a host frame (at most 21 bytes) arrives well inside a tick.
 * The 256-byte rings hold 2.5 ms of line time each way. */
#include <stdbool.h>
#include <stdint.h>

#include "board.h"
#include "imxrt1062.h"

#define RING 256u /* power of two: indices wrap by masking */

typedef struct {
    volatile uint8_t buf[RING];
    volatile uint32_t head; /* written by the producer */
    volatile uint32_t tail; /* written by the consumer */
} ring_t;

static ring_t g_rx;
static ring_t g_tx;
static volatile uint32_t g_rx_dropped; /* bytes lost to a full receive ring */

void board_link_init(void)
{
    g_rx.head = g_rx.tail = 0u;
    g_tx.head = g_tx.tail = 0u;
    g_rx_dropped = 0u;
    CCM_CSCDR1 = (CCM_CSCDR1 & ~CCM_CSCDR1_UART_CLK_PODF_MASK) | CCM_CSCDR1_UART_CLK_SEL;
    CCM_CCGR3 |= CCM_CCGR3_LPUART6;
    LPUART6_CTRL = 0u;
    LPUART6_BAUD = LPUART_BAUD_OSR(12u - 1u) | LPUART_BAUD_SBR(UART_ROOT_HZ / (12u * 1000000u));
    IOMUXC_MUX(MUX_GPIO_AD_B0_02) = 2u; /* LPUART6_TX */
    IOMUXC_MUX(MUX_GPIO_AD_B0_03) = 2u; /* LPUART6_RX */
    IOMUXC_LPUART6_RX_SELECT_INPUT = 1u; /* daisy chain: RX from GPIO_AD_B0_03 */
    IOMUXC_LPUART6_TX_SELECT_INPUT = 1u;
    LPUART6_STAT = LPUART_STAT_ERRORS;
    LPUART6_CTRL = LPUART_CTRL_TE | LPUART_CTRL_RE | LPUART_CTRL_RIE;
    NVIC_IPR8(IRQ_LPUART6) = 0x40u;
    NVIC_ISER(IRQ_LPUART6 / 32u) = 1u << (IRQ_LPUART6 % 32u);
}

void board_lpuart6_isr(void)
{
    uint32_t stat = LPUART6_STAT;
    if ((stat & LPUART_STAT_ERRORS) != 0u) {
        LPUART6_STAT = stat & LPUART_STAT_ERRORS; /* an overrun stops the receiver until cleared */
    }
    while ((LPUART6_STAT & LPUART_STAT_RDRF) != 0u) {
        const uint8_t b = (uint8_t)(LPUART6_DATA & 0xFFu);
        const uint32_t h = g_rx.head;
        if (h - g_rx.tail < RING) {
            g_rx.buf[h & (RING - 1u)] = b;
            g_rx.head = h + 1u;
        } else {
            ++g_rx_dropped; /* the parser resynchronises on the next sync pair */
        }
    }
    while ((LPUART6_STAT & LPUART_STAT_TDRE) != 0u && g_tx.tail != g_tx.head) {
        LPUART6_DATA = g_tx.buf[g_tx.tail & (RING - 1u)];
        g_tx.tail = g_tx.tail + 1u;
    }
    if (g_tx.tail == g_tx.head) {
        LPUART6_CTRL &= ~LPUART_CTRL_TIE;
    }
}

bool board_link_getc(uint8_t *b)
{
    const uint32_t t = g_rx.tail;
    if (t == g_rx.head) {
        return false;
    }
    *b = g_rx.buf[t & (RING - 1u)];
    g_rx.tail = t + 1u;
    return true;
}

bool board_link_send(const uint8_t *data, uint32_t n)
{
    uint32_t i;
    const uint32_t h = g_tx.head;
    if (RING - (h - g_tx.tail) < n) {
        return false; /* a whole frame or nothing: a half frame would only cost the host a resync */
    }
    for (i = 0u; i < n; ++i) {
        g_tx.buf[(h + i) & (RING - 1u)] = data[i];
    }
    g_tx.head = h + n;
    LPUART6_CTRL |= LPUART_CTRL_TIE;
    return true;
}
