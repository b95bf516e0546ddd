/* i.MX RT1062 (Teensy 4.1) peripheral addresses and bits the board files use; nothing else includes it.
 * Addresses and offsets from the i.MX RT1060 Reference Manual (rev. 3): memory map (ch. 2), CCM (ch. 14),
 * IOMUXC / IOMUXC_GPR (ch. 11), GPIO (ch. 12), LPUART (ch. 49), FlexPWM (ch. 55), RTWDOG (ch. 58), WDOG
 * (ch. 57); cross-checked against the addresses in PJRC's teensy4/imxrt.h (PaulStoffregen/cores). Cortex-M7
 * system registers (SysTick, SCB, NVIC, CPACR) from the ARMv7-M Architecture Reference Manual (B3.2). */
#ifndef BOARD_IMXRT1062_H
#define BOARD_IMXRT1062_H

#include <stdint.h>

#define REG32(addr) (*(volatile uint32_t *)(addr))
#define REG16(addr) (*(volatile uint16_t *)(addr))

/* ---- Cortex-M7 system control ---- */
#define SYST_CSR REG32(0xE000E010u)
#define SYST_RVR REG32(0xE000E014u)
#define SYST_CVR REG32(0xE000E018u)
#define SYST_CSR_ENABLE 0x1u
#define SYST_CSR_TICKINT 0x2u
#define SYST_CSR_CLKSOURCE 0x4u /* 1: processor clock; 0: the SoC's reference clock */
/* The RT1062's SysTick reference clock (CLKSOURCE = 0) is 100 kHz, independent of the core PLL
 * (the 24 MHz oscillator divided by 240; Teensy's startup.c uses it the same way, SYSTICK_EXT_FREQ). */
#define SYSTICK_REF_HZ 100000u

#define SCB_VTOR REG32(0xE000ED08u)
#define SCB_AIRCR REG32(0xE000ED0Cu)
#define SCB_SHPR3 REG32(0xE000ED20u)
#define SCB_SHCSR REG32(0xE000ED24u)
#define SCB_CPACR REG32(0xE000ED88u)
#define SCB_CPACR_CP10_CP11_FULL (0xFu << 20) /* full access to the FPU (coprocessors 10 and 11) */
#define SCB_SHCSR_FAULTS_ENA ((1u << 16) | (1u << 17) | (1u << 18)) /* MemManage, BusFault, UsageFault */
#define SCB_AIRCR_SYSRESETREQ (0x05FA0000u | 0x4u)
#define NVIC_ISER(n) REG32(0xE000E100u + 4u * (uint32_t)(n))
#define NVIC_ICER(n) REG32(0xE000E180u + 4u * (uint32_t)(n))
#define NVIC_IPR8(irq) (*(volatile uint8_t *)(0xE000E400u + (uint32_t)(irq)))
#define NVIC_NUM_IRQ 160u

/* ---- IOMUXC_GPR: FlexRAM banks and TCM sizes (RM 11.3) ---- */
#define IOMUXC_GPR_BASE 0x400AC000u
#define IOMUXC_GPR_GPR14 REG32(IOMUXC_GPR_BASE + 0x38u)
#define IOMUXC_GPR_GPR16 REG32(IOMUXC_GPR_BASE + 0x40u)
#define IOMUXC_GPR_GPR17 REG32(IOMUXC_GPR_BASE + 0x44u)

/* ---- CCM clock gates (RM 14.7.21-28): 2 bits per gate, 3 = on in run and wait ---- */
#define CCM_BASE 0x400FC000u
#define CCM_CSCDR1 REG32(CCM_BASE + 0x24u)
#define CCM_CCGR0 REG32(CCM_BASE + 0x68u)
#define CCM_CCGR3 REG32(CCM_BASE + 0x74u)
#define CCM_CCGR4 REG32(CCM_BASE + 0x78u)
#define CCM_CCGR5 REG32(CCM_BASE + 0x7Cu)
#define CCM_CSCDR1_UART_CLK_SEL (1u << 6) /* UART root from the 24 MHz oscillator */
#define CCM_CSCDR1_UART_CLK_PODF_MASK 0x3Fu
#define CCM_CCGR0_GPIO2 (3u << 30)
#define CCM_CCGR3_LPUART6 (3u << 6)
#define CCM_CCGR4_PWM2 (3u << 18)
#define CCM_CCGR4_PWM4 (3u << 22)
#define CCM_CCGR5_WDOG3 (3u << 4)
#define UART_ROOT_HZ 24000000u

/* ---- IOMUXC pad multiplexing (RM 11.6): SW_MUX_CTL_PAD_* at IOMUXC_BASE + offset, ALT in bits 2:0 ---- */
#define IOMUXC_BASE 0x401F8000u
#define IOMUXC_MUX(off) REG32(IOMUXC_BASE + (off))
#define MUX_GPIO_EMC_04 0x024u /* Teensy pin 2: FLEXPWM4_PWMA02 (ALT1) */
#define MUX_GPIO_EMC_06 0x02Cu /* pin 4: FLEXPWM2_PWMA00 (ALT1) */
#define MUX_GPIO_EMC_07 0x030u /* pin 33: FLEXPWM2_PWMB00 (ALT1) */
#define MUX_GPIO_EMC_08 0x034u /* pin 5: FLEXPWM2_PWMA01 (ALT1) */
#define MUX_GPIO_AD_B0_02 0x0C4u /* pin 1: LPUART6_TX (ALT2) */
#define MUX_GPIO_AD_B0_03 0x0C8u /* pin 0: LPUART6_RX (ALT2) */
#define MUX_GPIO_B0_00 0x13Cu /* pin 10: GPIO2_IO00 (ALT5) */
#define MUX_GPIO_B0_01 0x140u /* pin 12: GPIO2_IO01 */
#define MUX_GPIO_B0_02 0x144u /* pin 11: GPIO2_IO02 */
#define MUX_GPIO_B0_03 0x148u /* pin 13 (LED): GPIO2_IO03 */
#define MUX_GPIO_B0_10 0x164u /* pin 6: FLEXPWM2_PWMA02 (ALT2) */
#define MUX_GPIO_B0_11 0x168u /* pin 9: FLEXPWM2_PWMB02 (ALT2) */
#define MUX_GPIO_B1_00 0x17Cu /* pin 8: GPIO2_IO16 (ALT5) */
#define MUX_GPIO_B1_01 0x180u /* pin 7: GPIO2_IO17 */
#define MUX_GPIO_B1_02 0x184u /* pad GPIO_B1_02: GPIO2_IO18 (ALT5) */
#define IOMUXC_LPUART6_RX_SELECT_INPUT REG32(IOMUXC_BASE + 0x550u)
#define IOMUXC_LPUART6_TX_SELECT_INPUT REG32(IOMUXC_BASE + 0x554u)

/* ---- GPIO2 (RM 12.5) ---- */
#define GPIO2_BASE 0x401BC000u
#define GPIO2_GDIR REG32(GPIO2_BASE + 0x04u)
#define GPIO2_DR_SET REG32(GPIO2_BASE + 0x84u)
#define GPIO2_DR_CLEAR REG32(GPIO2_BASE + 0x88u)

/* ---- LPUART6 (RM 49.4) ---- */
#define LPUART6_BASE 0x40198000u
#define LPUART6_BAUD REG32(LPUART6_BASE + 0x10u)
#define LPUART6_STAT REG32(LPUART6_BASE + 0x14u)
#define LPUART6_CTRL REG32(LPUART6_BASE + 0x18u)
#define LPUART6_DATA REG32(LPUART6_BASE + 0x1Cu)
#define LPUART_BAUD_OSR(n) (((uint32_t)(n) & 0x1Fu) << 24) /* oversampling ratio - 1 */
#define LPUART_BAUD_SBR(n) ((uint32_t)(n) & 0x1FFFu)
#define LPUART_STAT_TDRE (1u << 23)
#define LPUART_STAT_RDRF (1u << 21)
#define LPUART_STAT_ERRORS ((1u << 19) | (1u << 18) | (1u << 17) | (1u << 16)) /* OR NF FE PF: w1c */
#define LPUART_CTRL_TIE (1u << 23)
#define LPUART_CTRL_RIE (1u << 21)
#define LPUART_CTRL_TE (1u << 19)
#define LPUART_CTRL_RE (1u << 18)
#define IRQ_LPUART6 25u

/* ---- FlexPWM (RM 55.8): submodule n at base + 0x60 n, 16-bit registers ---- */
#define FLEXPWM2_BASE 0x403E0000u
#define FLEXPWM4_BASE 0x403E8000u
#define PWM_SM(base, sm, off) REG16((base) + 0x60u * (uint32_t)(sm) + (off))
#define PWM_SM_INIT 0x02u
#define PWM_SM_CTRL2 0x04u
#define PWM_SM_CTRL 0x06u
#define PWM_SM_VAL0 0x0Au
#define PWM_SM_VAL1 0x0Eu
#define PWM_SM_VAL2 0x12u
#define PWM_SM_VAL3 0x16u
#define PWM_SM_VAL4 0x1Au
#define PWM_SM_VAL5 0x1Eu
#define PWM_SM_OCTRL 0x22u
#define PWM_SM_DISMAP0 0x2Cu
#define PWM_SM_DTCNT0 0x30u
#define PWM_OUTEN(base) REG16((base) + 0x180u)
#define PWM_MCTRL(base) REG16((base) + 0x188u)
#define PWM_FCTRL0(base) REG16((base) + 0x18Cu)
#define PWM_FSTS0(base) REG16((base) + 0x18Eu)
#define PWM_FFILT0(base) REG16((base) + 0x190u)
#define PWM_CTRL2_INDEP (1u << 13) /* A and B independent (no complementary pair, no dead time) */
#define PWM_CTRL_FULL (1u << 10)   /* reload at every full cycle */
#define PWM_OUTEN_A(sm) ((uint32_t)1u << (8u + (uint32_t)(sm)))
#define PWM_OUTEN_B(sm) ((uint32_t)1u << (4u + (uint32_t)(sm)))
#define PWM_MCTRL_LDOK(m) ((uint32_t)(m) & 0xFu)
#define PWM_MCTRL_CLDOK(m) (((uint32_t)(m) & 0xFu) << 4)
#define PWM_MCTRL_RUN(m) (((uint32_t)(m) & 0xFu) << 8)
/* IPG (bus) clock that counts the PWM period: 150 MHz once the core runs at 600 MHz (Teensy's clock
 * tree). This image does not reprogram the PLLs, so the frequency follows the boot ROM's bus clock;
 * the duty ratio, the only quantity the core commands, does not depend on it. */
#define PWM_IPG_HZ 150000000u

/* ---- Watchdogs (RM 57, 58) ---- */
#define WDOG1_BASE 0x400B8000u
#define WDOG2_BASE 0x400D0000u
#define WDOG_WMCR(base) REG16((base) + 0x08u) /* power-down counter: PDE (bit 0) is set at reset */
#define RTWDOG_BASE 0x400BC000u /* WDOG3 */
#define RTWDOG_CS REG32(RTWDOG_BASE + 0x00u)
#define RTWDOG_CNT REG32(RTWDOG_BASE + 0x04u)
#define RTWDOG_TOVAL REG32(RTWDOG_BASE + 0x08u)
#define RTWDOG_WIN REG32(RTWDOG_BASE + 0x0Cu)
#define RTWDOG_UNLOCK_KEY 0xD928C520u
#define RTWDOG_REFRESH_KEY 0xB480A602u
#define RTWDOG_CS_UPDATE (1u << 5)  /* configuration may be rewritten later (after an unlock) */
#define RTWDOG_CS_EN (1u << 7)
#define RTWDOG_CS_CLK_LPO (1u << 8) /* CLK = 01: the 32.768 kHz low-power oscillator */
#define RTWDOG_CS_ULK (1u << 11)
#define RTWDOG_CS_RCS (1u << 10)
#define RTWDOG_CS_CMD32EN (1u << 13)
#define RTWDOG_LPO_HZ 32768u

#endif
