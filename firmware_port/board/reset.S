/* Reset entry of the Teensy 4.1 image (the boot ROM jumps here through the IVT's entry field).
 * Runs before any RAM is trusted, so it touches no stack: it fixes the FlexRAM split first and only then
 * sets SP inside the DTCM it has just configured (the order PJRC's teensy4/startup.c ResetHandler uses).
 *
 * FlexRAM (RM rev. 3, 31.4 and IOMUXC_GPR 11.3): 16 banks of 32 KB, 2 bits each in GPR17
 * (01 OCRAM, 10 DTCM, 11 ITCM). We choose 4 ITCM, 4 DTCM, 8 OCRAM = 128/128/256 KB, the fuse default,
 * written explicitly so that the layout does not depend on the part's fuses; GPR16 bit 2 selects GPR17
 * over the fuses, bits 0/1 enable ITCM/DTCM; GPR14 bits 19:16 / 23:20 give the TCM sizes (8 = 128 KB).
 * The linker script (teensy41.ld) uses the same sizes. */
    .syntax unified
    .thumb
    .section .startup, "ax", %progbits
    .global psf_reset_handler
    .type psf_reset_handler, %function
    .thumb_func
psf_reset_handler:
    cpsid i                      /* no interrupt before the vector table is ours */
    ldr r0, =0x400AC000          /* IOMUXC_GPR */
    ldr r1, =0x5555AAFF          /* banks 0-3 ITCM, 4-7 DTCM, 8-15 OCRAM */
    str r1, [r0, #0x44]          /* GPR17 */
    ldr r1, [r0, #0x40]
    orr r1, r1, #0x7             /* FLEXRAM_BANK_CFG_SEL | INIT_DTCM_EN | INIT_ITCM_EN */
    str r1, [r0, #0x40]          /* GPR16 */
    ldr r1, [r0, #0x38]
    bic r1, r1, #0x00FF0000
    orr r1, r1, #0x00880000      /* CFGDTCMSZ = 8, CFGITCMSZ = 8: 128 KB each */
    str r1, [r0, #0x38]          /* GPR14 */
    dsb
    isb
    ldr r0, =__stack_top
    mov sp, r0
    bl psf_board_start           /* C: .data, .bss, FPU, vector table, then main; never returns */
1:  b 1b
    .size psf_reset_handler, . - psf_reset_handler
    .pool
