/* Minimal start for the MPS2 AN500 (Cortex-M7) under QEMU: vector table at 0 (the reset VTOR), copy .data,
 * zero .bss, enable the FPU (CPACR CP10/CP11, DSB, ISB) with FPSCR left at reset (round to nearest,
 * FZ = 0, DN = 0: the mode the core's parity needs, as on the Teensy), run main, report its status
 * through semihosting SYS_EXIT. Any fault ends the emulation with a failure status. */
#include <stdint.h>

#include "semihost.h"

extern uint32_t __data_start[];
extern uint32_t __data_end[];
extern const uint32_t __data_load[];
extern uint32_t __bss_start[];
extern uint32_t __bss_end[];
extern uint32_t __stack_top[];
extern int main(void);

#define SCB_CPACR (*(volatile uint32_t *)0xE000ED88u)

static void reset_handler(void);

static void fault_handler(void)
{
    semi_puts("psf_replay_m7: fault\n");
    semi_exit(1);
}

typedef void (*isr_t)(void);

typedef struct {
    uint32_t *initial_sp;
    isr_t handler[15]; /* exceptions 1..15; no interrupt is enabled */
} vectors_t;

__attribute__((section(".vectors"), used)) const vectors_t qemu_vectors = {
    __stack_top,
    {reset_handler, fault_handler, fault_handler, fault_handler, fault_handler, fault_handler, 0, 0, 0, 0,
     fault_handler, fault_handler, 0, fault_handler, fault_handler}};

static void reset_handler(void)
{
    uint32_t *dst;
    const uint32_t *src;
    uint32_t fpscr;
    for (dst = __data_start, src = __data_load; dst < __data_end; ++dst, ++src) {
        *dst = *src;
    }
    for (dst = __bss_start; dst < __bss_end; ++dst) {
        *dst = 0u;
    }
    SCB_CPACR |= 0xFu << 20;
    __asm__ volatile("dsb\n\tisb" ::: "memory");
    __asm__ volatile("vmrs %0, fpscr" : "=r"(fpscr));
    if ((fpscr & 0x07C00000u) != 0u) { /* AHP, DN, FZ, RMode */
        semi_puts("psf_replay_m7: FPSCR not at its reset mode\n");
        semi_exit(1);
    }
    semi_exit(main());
}
