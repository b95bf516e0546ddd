/* C start of the Teensy 4.1 image and its vector table (entered from board/reset.S with SP in DTCM).
 *
 * Order (ARMv7-M ARM B3.2.20 for CPACR; the Cortex-M7 TRM, "Enabling the FPU"):
 *   1. copy .data from its flash load address to DTCM, zero .bss (the core's state lives there);
 *   2. enable the FPU (CPACR CP10/CP11 full access) and complete the write with DSB + ISB before the first
 *      floating-point instruction;
 *   3. leave FPSCR at its reset value: round to nearest, FZ = 0 (subnormals kept), DN = 0 (NaN payloads
 *      propagate). Bit parity with the numpy float32 golden model needs exactly that mode, so we only
 *      check it (board_fpscr_at_reset) and refuse to drive motors if it is not;
 *   4. point VTOR at the flash vector table, enable the fault handlers, call main.
 * No libc: the copy loops are written out, and -fno-tree-loop-distribute-patterns keeps gcc from turning
 * them into memcpy/memset calls. */
#include <stdbool.h>
#include <stdint.h>

#include "board.h"
#include "imxrt1062.h"

extern uint32_t __data_start[];
extern uint32_t __data_end[];
extern const uint32_t __data_load[];
extern uint32_t __bss_start[];
extern uint32_t __bss_end[];
extern uint32_t __stack_top[];

extern int main(void);
void psf_board_start(void);
void psf_reset_handler(void);

/* Any fault or unexpected interrupt: motors off, then wait for the watchdog (if it is running it resets
 * the chip within its timeout; if the fault came before it was started we stay here, outputs off). */
static void fault_handler(void)
{
    board_pwm_off();
    for (;;) {
    }
}

typedef void (*psf_isr_t)(void);

typedef struct {
    uint32_t *initial_sp;
    psf_isr_t handler[15u + NVIC_NUM_IRQ]; /* exceptions 1..15, then IRQ 0..159 */
} psf_vector_table_t;

/* Exception numbers (ARMv7-M B1.5.2) minus one: the index into handler[]. */
#define VEC_RESET 0u
#define VEC_SYSTICK 14u
#define VEC_IRQ(n) (15u + (n))
#define FAULT4 fault_handler, fault_handler, fault_handler, fault_handler
#define FAULT16 FAULT4, FAULT4, FAULT4, FAULT4

__attribute__((section(".vectors"), used)) const psf_vector_table_t psf_vectors = {
    __stack_top,
    {
        psf_reset_handler, /* 1 reset */
        fault_handler,     /* 2 NMI */
        fault_handler,     /* 3 HardFault */
        fault_handler,     /* 4 MemManage */
        fault_handler,     /* 5 BusFault */
        fault_handler,     /* 6 UsageFault */
        0, 0, 0, 0,        /* 7-10 reserved */
        fault_handler,     /* 11 SVCall */
        fault_handler,     /* 12 DebugMonitor */
        0,                 /* 13 reserved */
        fault_handler,     /* 14 PendSV */
        board_systick_isr, /* 15 SysTick: the 1 kHz tick */
        /* IRQ 0..24 */
        FAULT16, FAULT4, FAULT4, fault_handler,
        board_lpuart6_isr, /* IRQ 25: the host link */
        /* IRQ 26..80 (55 entries) */
        FAULT16, FAULT16, FAULT16, FAULT4, fault_handler, fault_handler, fault_handler,
        board_gpio1_hi_isr, /* IRQ 81: GPIO1 16..31, the encoder lines */
        /* IRQ 82..159 (78 entries) */
        FAULT16, FAULT16, FAULT16, FAULT16, FAULT4, FAULT4, FAULT4, fault_handler, fault_handler,
    }};

void psf_board_start(void)
{
    uint32_t *dst;
    const uint32_t *src;
    for (dst = __data_start, src = __data_load; dst < __data_end; ++dst, ++src) {
        *dst = *src;
    }
    for (dst = __bss_start; dst < __bss_end; ++dst) {
        *dst = 0u;
    }
    SCB_CPACR |= SCB_CPACR_CP10_CP11_FULL;
    __asm__ volatile("dsb\n\tisb" ::: "memory");
    SCB_VTOR = (uint32_t)(uintptr_t)&psf_vectors;
    SCB_SHCSR |= SCB_SHCSR_FAULTS_ENA;
    __asm__ volatile("dsb\n\tisb\n\tcpsie i" ::: "memory");
    (void)main();
    fault_handler(); /* main never returns; if it did, nothing may keep driving */
}

bool board_fpscr_at_reset(void)
{
    uint32_t fpscr;
    __asm__ volatile("vmrs %0, fpscr" : "=r"(fpscr));
    /* AHP (26), DN (25), FZ (24), RMode (23:22) must all be zero */
    return (fpscr & 0x07C00000u) == 0u;
}
