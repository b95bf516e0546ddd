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

/* ---- Clocks (RM 14.7 CCM, 14.8 CCM_ANALOG; DCDC ch. 19): board/clocks.c ---- */
#define CCM_CACRR REG32(CCM_BASE + 0x10u)  /* ARM_PODF 2:0 */
#define CCM_CBCDR REG32(CCM_BASE + 0x14u)  /* PERIPH_CLK2_PODF 29:27, PERIPH_CLK_SEL 25, AHB_PODF 12:10, IPG_PODF 9:8 */
#define CCM_CBCMR REG32(CCM_BASE + 0x18u)  /* PRE_PERIPH_CLK_SEL 19:18, PERIPH_CLK2_SEL 13:12 */
#define CCM_CSCDR2 REG32(CCM_BASE + 0x38u) /* LPI2C_CLK_PODF 24:19, LPI2C_CLK_SEL 18 */
#define CCM_CDHIPR REG32(CCM_BASE + 0x48u) /* divider / mux handshake busy bits */
#define CCM_CCGR1 REG32(CCM_BASE + 0x6Cu)
#define CCM_CCGR2 REG32(CCM_BASE + 0x70u)
#define CCM_CBCDR_PERIPH_CLK2_PODF_MASK (7u << 27)
#define CCM_CBCDR_PERIPH_CLK_SEL (1u << 25)
#define CCM_CBCDR_AHB_PODF_MASK (7u << 10)
#define CCM_CBCDR_AHB_PODF(n) (((uint32_t)(n) & 7u) << 10)
#define CCM_CBCDR_IPG_PODF_MASK (3u << 8)
#define CCM_CBCDR_IPG_PODF(n) (((uint32_t)(n) & 3u) << 8)
#define CCM_CBCMR_PRE_PERIPH_CLK_SEL_MASK (3u << 18)
#define CCM_CBCMR_PRE_PERIPH_CLK_SEL_PLL1 (3u << 18) /* divided PLL1: PLL1 / (ARM_PODF + 1) */
#define CCM_CBCMR_PERIPH_CLK2_SEL_MASK (3u << 12)
#define CCM_CBCMR_PERIPH_CLK2_SEL_OSC (1u << 12)
#define CCM_CDHIPR_AHB_PODF_BUSY (1u << 1)
#define CCM_CDHIPR_PERIPH2_CLK_SEL_BUSY (1u << 3)
#define CCM_CDHIPR_PERIPH_CLK_SEL_BUSY (1u << 5)
#define CCM_CDHIPR_ARM_PODF_BUSY (1u << 16)
#define CCM_CSCDR2_LPI2C_CLK_SEL_OSC (1u << 18) /* LPI2C root from the 24 MHz oscillator */
#define CCM_CSCDR2_LPI2C_CLK_PODF_MASK (0x3Fu << 19)
#define CCM_CCGR1_GPIO1 (3u << 26)
#define CCM_CCGR2_LPI2C1 (3u << 6)
#define CCM_CCGR2_LPI2C3 (3u << 10)
#define CCM_ANALOG_PLL_ARM REG32(0x400D8000u)
#define CCM_ANALOG_PLL_ARM_LOCK (1u << 31)
#define CCM_ANALOG_PLL_ARM_BYPASS (1u << 16)
#define CCM_ANALOG_PLL_ARM_ENABLE (1u << 13)
#define CCM_ANALOG_PLL_ARM_POWERDOWN (1u << 12)
#define CCM_ANALOG_PLL_ARM_DIV_SELECT(n) ((uint32_t)(n) & 0x7Fu)
#define DCDC_REG0 REG32(0x40080000u)
#define DCDC_REG3 REG32(0x4008000Cu)
#define DCDC_REG0_STS_DC_OK (1u << 31)
#define DCDC_REG3_TRG_MASK 0x1Fu /* core voltage 0.8 V + 25 mV * TRG */
#define OSC_HZ 24000000u
#define LPI2C_ROOT_HZ OSC_HZ

/* ---- Cortex-M7 cycle counter (ARMv7-M C1.8 DWT): the sensors' scheduler clock ---- */
#define ARM_DEMCR REG32(0xE000EDFCu)
#define ARM_DEMCR_TRCENA (1u << 24)
#define ARM_DWT_CTRL REG32(0xE0001000u)
#define ARM_DWT_CTRL_CYCCNTENA 1u
#define ARM_DWT_CYCCNT REG32(0xE0001004u)
#define ARM_DWT_LAR REG32(0xE0001FB0u)
#define ARM_DWT_LAR_KEY 0xC5ACCE55u

/* ---- LPI2C1 and LPI2C3 (RM 47; registers in board/lpi2c.h) and their pads ---- */
#define LPI2C1_BASE 0x403F0000u
#define LPI2C3_BASE 0x403F8000u
#define IRQ_GPIO1_16_31 81u
/* GPIO_AD_B1_nn: mux at IOMUXC + 0x0FC + 4 nn, pad control at IOMUXC + 0x2EC + 4 nn */
#define MUX_AD_B1(nn) IOMUXC_MUX(0x0FCu + 4u * (uint32_t)(nn))
#define PAD_AD_B1(nn) REG32(IOMUXC_BASE + 0x2ECu + 4u * (uint32_t)(nn))
#define IOMUXC_MUX_SION 0x10u /* input path on even when the pad is an output (I2C reads its own SDA/SCL) */
#define IOMUXC_LPI2C1_SCL_SELECT_INPUT REG32(IOMUXC_BASE + 0x4CCu)
#define IOMUXC_LPI2C1_SDA_SELECT_INPUT REG32(IOMUXC_BASE + 0x4D0u)
#define IOMUXC_LPI2C3_SCL_SELECT_INPUT REG32(IOMUXC_BASE + 0x4DCu)
#define IOMUXC_LPI2C3_SDA_SELECT_INPUT REG32(IOMUXC_BASE + 0x4E0u)
/* pad control fields (RM 11.6 SW_PAD_CTL_PAD_*) */
#define PAD_HYS (1u << 16)
#define PAD_PUS(n) (((uint32_t)(n) & 3u) << 14) /* 2: 100 k pull-up, 3: 22 k pull-up */
#define PAD_PUE (1u << 13)
#define PAD_PKE (1u << 12)
#define PAD_ODE (1u << 11)
#define PAD_SPEED(n) (((uint32_t)(n) & 3u) << 6)
#define PAD_DSE(n) (((uint32_t)(n) & 7u) << 3)
#define PAD_SRE 1u

/* ---- GPIO1 (RM 12.5): the encoder lines ---- */
#define GPIO1_BASE 0x401B8000u
#define GPIO1_GDIR REG32(GPIO1_BASE + 0x04u)
#define GPIO1_PSR REG32(GPIO1_BASE + 0x08u)
#define GPIO1_IMR REG32(GPIO1_BASE + 0x14u)
#define GPIO1_ISR REG32(GPIO1_BASE + 0x18u)      /* w1c */
#define GPIO1_EDGE_SEL REG32(GPIO1_BASE + 0x1Cu) /* 1: interrupt on both edges (overrides ICR) */
#define IOMUXC_GPR_GPR26 REG32(IOMUXC_GPR_BASE + 0x68u) /* 0: GPIO1 pads on the standard GPIO1, not GPIO6 */

#endif
