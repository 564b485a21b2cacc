/* Minimal start-up for qemu's mps2-an386 (Cortex-M4F): vector table, FPU on,
 * .data copied, .bss cleared, newlib's semihosting (librdimon) initialised,
 * main() called, its status handed to exit() (semihosting SYS_EXIT). A fault
 * prints its name through semihosting and stops qemu with a failure. */
#include <stdint.h>
#include <stdlib.h>

extern uint32_t __data_load__, __data_start__, __data_end__, __bss_start__, __bss_end__;
extern uint32_t __stack_top__;
extern int main(int argc, char **argv);
extern void initialise_monitor_handles(void);

void Reset_Handler(void);
void Fault_Handler(void);
void _init(void);
void _fini(void);

/* Semihosting: SYS_WRITE0 (0x04) a message, then SYS_EXIT (0x18) with
 * ADP_Stopped_RunTimeErrorUnknown (0x20023): qemu exits with status 1. */
static void semihost(uint32_t op, const void *arg)
{
    register uint32_t r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
}

void Fault_Handler(void)
{
    semihost(0x04, "FAULT: unexpected exception (HardFault, MemManage, BusFault, UsageFault)\n");
    semihost(0x18, (const void *)0x20023);
    for (;;) {
    }
}

typedef void (*handler)(void);

/* The vector table: initial stack pointer, then reset and the 14 system
 * exceptions (no device interrupt is enabled). */
struct vector_table {
    uint32_t *stack;
    handler exceptions[15];
};

__attribute__((section(".vectors"), used)) static const struct vector_table vectors = {
    &__stack_top__,
    {Reset_Handler, Fault_Handler, Fault_Handler, Fault_Handler, Fault_Handler, Fault_Handler,
     0, 0, 0, 0, Fault_Handler, Fault_Handler, 0, Fault_Handler, Fault_Handler}};

void _init(void)
{
}

void _fini(void)
{
}

void Reset_Handler(void)
{
    volatile uint32_t *src, *dst;
    static char name[] = "runner";
    static char *argv[] = {name, 0};
    /* CPACR: full access to CP10 and CP11 (the FPU), before any FP instruction */
    *(volatile uint32_t *)0xE000ED88u |= 0xFu << 20;
    __asm__ volatile("dsb\n\tisb" ::: "memory");
    for (src = &__data_load__, dst = &__data_start__; dst < &__data_end__;) {
        *dst++ = *src++;
    }
    for (dst = &__bss_start__; dst < &__bss_end__;) {
        *dst++ = 0u;
    }
    initialise_monitor_handles();
    exit(main(1, argv));
}
