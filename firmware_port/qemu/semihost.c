/* Semihosting calls for the QEMU replay (operation numbers from the ARM semihosting specification). */
#include "semihost.h"

#define SYS_OPEN 0x01u
#define SYS_CLOSE 0x02u
#define SYS_WRITE0 0x04u
#define SYS_WRITE 0x05u
#define SYS_READ 0x06u
#define SYS_FLEN 0x0Cu
#define SYS_GET_CMDLINE 0x15u
#define SYS_EXIT 0x18u
#define ADP_STOPPED_APPLICATION_EXIT 0x20026u
#define ADP_STOPPED_RUNTIME_ERROR 0x20023u

static int32_t semi_call(uint32_t op, const void *arg)
{
    register uint32_t r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
    return (int32_t)r0;
}

static uint32_t length(const char *s)
{
    uint32_t n = 0u;
    while (s[n] != '\0') {
        ++n;
    }
    return n;
}

int32_t semi_open(const char *path, uint32_t mode)
{
    const uint32_t a[3] = {(uint32_t)(uintptr_t)path, mode, length(path)};
    return semi_call(SYS_OPEN, a);
}

int32_t semi_close(int32_t handle)
{
    const uint32_t a[1] = {(uint32_t)handle};
    return semi_call(SYS_CLOSE, a);
}

int32_t semi_flen(int32_t handle)
{
    const uint32_t a[1] = {(uint32_t)handle};
    return semi_call(SYS_FLEN, a);
}

int32_t semi_read(int32_t handle, uint8_t *buf, uint32_t n)
{
    const uint32_t a[3] = {(uint32_t)handle, (uint32_t)(uintptr_t)buf, n};
    return semi_call(SYS_READ, a);
}

int32_t semi_write(int32_t handle, const uint8_t *buf, uint32_t n)
{
    const uint32_t a[3] = {(uint32_t)handle, (uint32_t)(uintptr_t)buf, n};
    return semi_call(SYS_WRITE, a);
}

int32_t semi_cmdline(char *buf, uint32_t size)
{
    uint32_t a[2] = {(uint32_t)(uintptr_t)buf, size};
    return semi_call(SYS_GET_CMDLINE, a);
}

void semi_puts(const char *s)
{
    (void)semi_call(SYS_WRITE0, s);
}

void semi_exit(int status)
{
    /* AArch32: r1 holds the reason code itself, not a block */
    register uint32_t r0 __asm__("r0") = SYS_EXIT;
    register uint32_t r1 __asm__("r1") = status == 0 ? ADP_STOPPED_APPLICATION_EXIT : ADP_STOPPED_RUNTIME_ERROR;
    __asm__ volatile("bkpt 0xAB" : : "r"(r0), "r"(r1) : "memory");
    for (;;) {
    }
}
