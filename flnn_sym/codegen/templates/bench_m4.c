/* bench_m4.c -- ${p}_torque + ${p}_step on a Cortex-M4F under qemu-arm (Linux user mode),
 * and the same job written by hand (hand.c).
 *
 * usage: bench_m4 STEPS [hand], or bench_m4 cN (calibration: a 2-instruction loop run
 * N >= 1 times); with "hand" the hand-written code runs instead of the library
 * Built freestanding (no C runtime start files): _start calls main with argc and argv from
 * the stack and ends with Linux's exit system call, and main's one line of output goes out
 * through Linux's write, so nothing but the library, libm and libgcc runs between them.
 * It prints the sum of the torques (its bits, in hex) and the OR of the statuses.
 */
#include <stdint.h>
#include <string.h>

#include "${p}.h"
#include "hand.h"

#define SETS ${sets}
#define H ${h}
${inputs}
${delta0}

static long linux_call(long number, long a, long b, long c)
{
    register long r0 __asm__("r0") = a;
    register long r1 __asm__("r1") = b;
    register long r2 __asm__("r2") = c;
    register long r7 __asm__("r7") = number;
    __asm__ volatile("svc 0" : "+r"(r0) : "r"(r1), "r"(r2), "r"(r7) : "memory");
    return r0;
}

static char *hex(char *out, uint64_t bits, int digits)
{
    int i;
    for (i = digits - 1; i >= 0; --i) {
        *out++ = "0123456789abcdef"[(bits >> (4 * i)) & 15u];
    }
    return out;
}

int main(int argc, char **argv)
{
    static char line[64];
    char *end = line;
    long steps = 0, i;
    uint32_t status = 0u;
    ${p}_real tau[2], sum = 0;
    uint64_t bits = 0;
    ${p}_state s;
    hand_state hs;
    const char *c;
    if (argc != 2 && !(argc == 3 && argv[2][0] == 'h')) {
        return 2;
    }
    for (c = argv[1] + (argv[1][0] == 'c'); *c >= '0' && *c <= '9'; ++c) {
        steps = 10 * steps + (*c - '0');
    }
    if (argv[1][0] == 'c') {        /* calibration: a loop of 2 instructions, STEPS times */
        __asm__ volatile("1: subs %0, %0, #1\n\tbne 1b" : "+r"(steps) : : "cc");
        return 0;
    }
    status |= (uint32_t)${p}_init(&s, ${cid});
    hand_init(&hs, hand_delta0);
    for (i = 0; i < steps; ++i) {
        const ${p}_real *x = bench_inputs + 10 * (i % SETS);
        if (argc == 3) {
            status |= (uint32_t)hand_torque(&hs, (${p}_real)i * H, x, x + 2, x + 4, x + 6, x + 8,
                                            tau);
            status |= (uint32_t)hand_step(&hs, H);
        } else {
            status |= (uint32_t)${p}_torque(&s, (${p}_real)i * H, x, x + 2, x + 4, x + 6, x + 8,
                                            tau);
            status |= (uint32_t)${p}_step(&s, H);
        }
        sum += tau[0] + tau[1];
    }
    memcpy(&bits, &sum, sizeof sum);
    memcpy(end, "checksum ", 9);
    end = hex(end + 9, bits, 2 * (int)sizeof sum);
    memcpy(end, " status ", 8);
    end = hex(end + 8, status, 8);
    *end++ = '\n';
    linux_call(4, 1, (long)line, (long)(end - line));
    return status == 0u ? 0 : 1;
}

__attribute__((naked, noreturn)) void _start(void)
{
    __asm__ volatile("ldr r0, [sp]\n\t"
                     "add r1, sp, #4\n\t"
                     "bl main\n\t"
                     "movs r7, #1\n\t"
                     "svc 0\n");
}
