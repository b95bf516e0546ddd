/* ARM semihosting (ARM DUI 0471 / "Semihosting for AArch32 and AArch64", v2): the few operations the
 * replay under qemu-system-arm needs. BKPT 0xAB with the operation in r0 and a parameter block in r1;
 * QEMU serves them with -semihosting-config enable=on,target=native. */
#ifndef SEMIHOST_H
#define SEMIHOST_H

#include <stdint.h>

#define SEMI_MODE_RB 1u /* fopen "rb" */
#define SEMI_MODE_WB 5u /* fopen "wb" */

/* handle, or -1 */
int32_t semi_open(const char *path, uint32_t mode);
int32_t semi_close(int32_t handle);
/* length of an open file [bytes], or -1 */
int32_t semi_flen(int32_t handle);
/* bytes NOT transferred (0: all of them), or -1 */
int32_t semi_read(int32_t handle, uint8_t *buf, uint32_t n);
int32_t semi_write(int32_t handle, const uint8_t *buf, uint32_t n);
/* the command line QEMU was given (arg=...), NUL-terminated in buf; 0 on success */
int32_t semi_cmdline(char *buf, uint32_t size);
void semi_puts(const char *s);
/* ends the emulation: status 0 -> QEMU exits 0, anything else -> QEMU exits 1 */
void semi_exit(int status) __attribute__((noreturn));

#endif
