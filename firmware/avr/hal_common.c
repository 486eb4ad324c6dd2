/* AVR HAL shared by both boards: interrupts, clock (Timer0), UART0, EEPROM, watchdog, reset
 * cause, entropy, status LED. */
#include <avr/eeprom.h>
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <avr/wdt.h>

#include "../hal/hal.h"
#include "pins_avr.h"

/* avr/crt.S has NS_VECTORS entries: an ISR past them would never run (Makefile, VECTORS_*) */
#if defined(NS_VECTORS) && (TIMER0_OVF_vect_num >= NS_VECTORS || \
    USART_RX_vect_num >= NS_VECTORS || \
    USART_UDRE_vect_num >= NS_VECTORS)
#error "an ISR of this file is past the vector table: raise VECTORS_<board> in the Makefile"
#endif

#ifndef NS_BAUD
#define NS_BAUD 115200UL
#endif
#ifndef NS_UART_RX_SIZE
#define NS_UART_RX_SIZE 64
#endif
#ifndef NS_UART_TX_SIZE
#define NS_UART_TX_SIZE 128
#endif
#if (NS_UART_RX_SIZE & (NS_UART_RX_SIZE - 1)) || (NS_UART_TX_SIZE & (NS_UART_TX_SIZE - 1)) || \
    NS_UART_TX_SIZE > 256
#error "UART ring sizes must be powers of two, at most 256"
#endif

/* ---- reset cause: read before anything else, then stop a watchdog left running ------------- */
/* After a watchdog reset the WDT stays enabled at its shortest period: it must be switched off
 * before the C runtime has even cleared .bss.  Optiboot clears MCUSR itself and hands the flags
 * over in r2, so when MCUSR reads 0 the flags are taken from there. */
static uint8_t reset_cause __attribute__((section(".noinit")));
void ns_early_init(void) __attribute__((naked, used, section(".init3")));
void ns_early_init(void)
{
    uint8_t m = MCUSR;
    if (m == 0) {
        __asm__ __volatile__("mov %0, r2" : "=r"(m));
    }
    reset_cause = m & 0x0F;
    MCUSR = 0;
    wdt_disable();
}

uint8_t hal_reset_flags(void)
{
    return reset_cause;
}

/* ---- interrupts --------------------------------------------------------------------------- */
hal_irq_t hal_irq_save(void)
{
    hal_irq_t s = SREG;
    cli();
    return s;
}

void hal_irq_restore(hal_irq_t s)
{
    SREG = s;
}

/* ---- clock: Timer0 overflow every 1024 us (prescaler 64), as the lift PWM also wants --------
 * Only milliseconds and a fraction in 8 us units are counted: 1024 us = 1 ms + 3 x 8 us, and
 * micros = ms * 1000 + fract * 8 + TCNT0 * 4 is exact and wraps cleanly modulo 2^32. */
static volatile uint32_t t0_millis;
static volatile uint8_t t0_fract;
#ifdef NS_CLOCK_NO_MUL
/* A board that links no multiply otherwise (the bed board) keeps micros = t0_millis * 1000 +
 * t0_fract * 8 as a counter of its own (+1024 per overflow): less code than the libgcc
 * multiplies.  Not volatile: only read with interrupts masked, fenced by a memory barrier. */
static uint32_t t0_micros;
#endif

ISR(TIMER0_OVF_vect)
{
    uint8_t f = (uint8_t)(t0_fract + 3);
    uint8_t m = 1;
    if (f >= 125) {
        f = (uint8_t)(f - 125);
        m = 2;
    }
    t0_fract = f;
    t0_millis += m;
#ifdef NS_CLOCK_NO_MUL
    t0_micros += 1024;
#endif
}

static void clock_init(void)
{
    TCCR0A = _BV(WGM01) | _BV(WGM00); /* fast PWM; OC0A connected only while the lift runs */
    TCCR0B = _BV(CS01) | _BV(CS00);
    TIMSK0 = _BV(TOIE0);
}

uint32_t hal_millis(void)
{
    uint8_t s = SREG;
    uint32_t m;
    cli();
    m = t0_millis;
    SREG = s;
    return m;
}

uint32_t hal_micros(void)
{
    uint8_t s = SREG;
    uint32_t m;
    uint8_t t;
#ifdef NS_CLOCK_NO_MUL
    cli();
    m = t0_micros;
    __asm__ __volatile__("" ::: "memory");
#else
    uint16_t f;
    cli();
    m = t0_millis;
    f = (uint16_t)(t0_fract * 8u);
#endif
    t = TCNT0;
    if ((TIFR0 & _BV(TOV0)) && t < 255) {
#ifdef NS_CLOCK_NO_MUL
        m += 1024; /* overflowed while interrupts were masked */
#else
        f += 1024; /* overflowed while interrupts were masked */
#endif
    }
    SREG = s;
#ifdef NS_CLOCK_NO_MUL
    return m + (uint16_t)(t * 4u);
#else
    return m * 1000u + f + (uint16_t)(t * 4u);
#endif
}

/* ---- UART0: 8N1, U2X (115200 at 16 MHz: UBRR 16, +2.1 %; U1X would be -3.5 %) ------------- */
static volatile uint8_t rx_buf[NS_UART_RX_SIZE];
static volatile uint8_t rx_head, rx_tail;
static volatile uint16_t rx_lost;
static volatile uint8_t tx_buf[NS_UART_TX_SIZE];
static volatile uint8_t tx_head, tx_tail;

ISR(USART_RX_vect)
{
    uint8_t b = UDR0;
    uint8_t h = (uint8_t)((rx_head + 1) & (NS_UART_RX_SIZE - 1));
    if (h == rx_tail) {
        rx_lost++;
        return;
    }
    rx_buf[rx_head] = b;
    rx_head = h;
}

ISR(USART_UDRE_vect)
{
    uint8_t t = tx_tail;
    if (t == tx_head) {
        UCSR0B &= (uint8_t)~_BV(UDRIE0);
        return;
    }
    UDR0 = tx_buf[t];
    tx_tail = (uint8_t)((t + 1) & (NS_UART_TX_SIZE - 1));
}

void hal_uart_init(void)
{
    uint16_t ubrr = (uint16_t)((F_CPU + 4UL * NS_BAUD) / (8UL * NS_BAUD) - 1);
    UCSR0A = _BV(U2X0); /* first: the divisor below is for double speed */
    UBRR0H = (uint8_t)(ubrr >> 8);
    UBRR0L = (uint8_t)ubrr;
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
}

uint8_t hal_uart_getc(uint8_t *b)
{
    uint8_t t = rx_tail;
    if (t == rx_head) {
        return 0;
    }
    *b = rx_buf[t];
    rx_tail = (uint8_t)((t + 1) & (NS_UART_RX_SIZE - 1));
    return 1;
}

uint8_t hal_uart_tx_free(void)
{
    return (uint8_t)((tx_tail - tx_head - 1) & (NS_UART_TX_SIZE - 1));
}

void hal_uart_put(uint8_t b)
{
    uint8_t h = tx_head;
    tx_buf[h] = b;
    tx_head = (uint8_t)((h + 1) & (NS_UART_TX_SIZE - 1));
}

void hal_uart_kick(void)
{
    UCSR0A = _BV(U2X0) | _BV(TXC0); /* clear "transmit complete" (U2X0 is always set) */
    UCSR0B |= _BV(UDRIE0);
}

uint8_t hal_uart_tx_idle(void)
{
    return tx_head == tx_tail && (UCSR0A & _BV(TXC0));
}

/* Idle sleep (SMCR = SE, set once by the caller) until the next interrupt, unless there is work
 * the pass that just ended has not seen: a received byte, or a clock tick since it read the
 * clock (`ms`, the low byte of that reading).  Checked with interrupts masked, and SEI runs
 * the SLEEP after it before any interrupt: one that comes after the check ends the sleep
 * instead of waiting (up to a tick) for the next one. */
void hal_idle(uint8_t ms)
{
    cli();
    /* only the clock's low byte (little-endian): a volatile uint32_t would load all four */
    if (rx_head == rx_tail && *(volatile uint8_t *)&t0_millis == ms) {
        sei();
        sleep_cpu();
    }
    sei();
}

uint16_t hal_uart_rx_overflow(void)
{
    uint8_t s = SREG;
    uint16_t n;
    cli();
    n = rx_lost;
    SREG = s;
    return n;
}

/* ---- EEPROM (a byte write takes 3.4 ms: keep the watchdog fed) ----------------------------- */
void hal_eeprom_read(uint16_t addr, void *dst, uint8_t n)
{
    eeprom_read_block(dst, (const void *)addr, n);
}

void hal_eeprom_write(uint16_t addr, const void *src, uint8_t n)
{
    const uint8_t *p = (const uint8_t *)src;
    while (n--) {
        wdt_reset();
        eeprom_update_byte((uint8_t *)addr++, *p++);
    }
}

/* ---- watchdog, reboot, entropy ------------------------------------------------------------ */
void hal_wdt_kick(void)
{
    wdt_reset();
}

void hal_reboot(void)
{
    cli();
    wdt_enable(WDTO_15MS);
    for (;;) {
    }
}

/* Random-ish: the low bits of ADC conversions of floating/noisy inputs, mixed with the clock. */
uint32_t hal_entropy(void)
{
    uint32_t h = 0;
    uint8_t i;
    uint16_t guard;
    for (i = 0; i < 32; i++) {
        ADMUX = (uint8_t)(_BV(REFS0) | (i & 7));
        ADCSRA = (uint8_t)(_BV(ADEN) | _BV(ADSC) | _BV(ADPS2) | _BV(ADPS1) | _BV(ADPS0));
        for (guard = 2000; (ADCSRA & _BV(ADSC)) && guard; guard--) {
        }
#ifdef NS_CLOCK_NO_MUL
        h += ((h << 8) | (h >> 24)) + (uint8_t)(ADCL ^ TCNT0 ^ TCNT1L); /* byte moves, no multiply */
#else
        h = h * 33u + (uint8_t)(ADCL ^ TCNT0 ^ TCNT1L);
#endif
        (void)ADCH;
    }
    ADCSRA = 0;
    return h;
}

/* ---- status LED --------------------------------------------------------------------------- */
void hal_status_led(uint8_t on)
{
    if (on) {
        NS_SET(STATUS_LED);
    } else {
        NS_CLR(STATUS_LED);
    }
}

/* Called first thing in main(): clock, UART, LED, watchdog. */
void hal_common_init(void)
{
    NS_OUT_LOW(STATUS_LED);
    clock_init();
    hal_uart_init();
    wdt_enable(WDTO_500MS);
}
