/* Harness probe on the nightstand pins: UART echo, TWI master to the Nunchuck, ADC0, servo
 * pulses on Timer1, lift PWM on OC0A, limit switches, watchdog reset.  Text commands, one
 * letter each, answered by one line:
 *   E            echo every byte from now on (until reset)
 *   I            Nunchuck init (F0 55, FB 00)      -> "I <status log>\n"
 *   R            write 00, wait 1 ms, read 6       -> "R <status log> <12 hex digits>\n"
 *   A            read ADC0 (AVcc reference)        -> "A <3 hex digits>\n"
 *   S ch hi lo   servo ch pulse width (us)         -> "S\n"
 *   P duty       OCR0A (fast PWM, non-inverting)   -> "P\n"
 *   L / l        limit switches with / without pull-ups -> "L <top><bottom>\n"
 *   T            milliseconds since boot           -> "T <8 hex digits>\n"
 *   W            watchdog reset (15 ms)
 *   X            INT1 (PD3) at low level: enabled with the pin already low, then enabled with
 *                the pin high and the pin then pulled low -> "X <count> <count>\n" (2 hex
 *                digits each: how often INT1_vect ran in 2 ms; it disables itself at 0x32)
 * At boot it prints "B <MCUSR>\n".  The status log is the TWSR value of every TWI interrupt. */
#include <avr/wdt.h>
#include <util/delay.h>

#include "probe_common.h"

static uint8_t mcusr_at_boot __attribute__((section(".noinit")));

void early(void) __attribute__((naked, used, section(".init3")));
void early(void)
{
    mcusr_at_boot = MCUSR;
    MCUSR = 0;
    wdt_disable();
}

/* ---- servos: four 5 ms slots of a 20 ms frame, Timer1 CTC at 0.5 us ---------------------- */
static volatile uint16_t servo_us[4] = {1500, 1000, 2000, 1250};
static const uint8_t servo_bit[4] = {NS_PIN_DOOR_SERVO_BIT, NS_PIN_TRAY0_SERVO_BIT,
                                     NS_PIN_TRAY1_SERVO_BIT, NS_PIN_TRAY2_SERVO_BIT};
static uint8_t servo_ch, servo_phase;

ISR(TIMER1_COMPA_vect)
{
    uint16_t w = servo_us[servo_ch];
    if (!servo_phase) {
        PORTB |= 1 << servo_bit[servo_ch];
        OCR1A = 2 * w - 1;
        servo_phase = 1;
    } else {
        PORTB &= ~(1 << servo_bit[servo_ch]);
        OCR1A = 2 * (5000 - w) - 1;
        servo_phase = 0;
        servo_ch = (servo_ch + 1) & 3;
    }
}

/* ---- TWI master, interrupt-driven (simavr 1.6 sets TWINT before TWSR when polled) ---------- */
static volatile uint8_t tw_sla, tw_len, tw_idx, tw_done, tw_buf[8], tw_log[16], tw_nlog;

#define TW_GO ((1 << TWINT) | (1 << TWEN) | (1 << TWIE))

ISR(TWI_vect)
{
    uint8_t st = TWSR & 0xF8;
    if (tw_nlog < sizeof(tw_log))
        tw_log[tw_nlog++] = st;
    switch (st) {
    case 0x08:
    case 0x10:
        TWDR = tw_sla;
        TWCR = TW_GO;
        return;
    case 0x18: /* SLA+W ACK; simavr 1.6 reports 0x28 here */
    case 0x28:
        if (tw_idx < tw_len) {
            TWDR = tw_buf[tw_idx++];
            TWCR = TW_GO;
            return;
        }
        break;
    case 0x40:
        TWCR = TW_GO | (tw_len > 1 ? 1 << TWEA : 0);
        return;
    case 0x50:
        tw_buf[tw_idx++] = TWDR;
        TWCR = TW_GO | (tw_idx < tw_len - 1 ? 1 << TWEA : 0);
        return;
    case 0x58:
        tw_buf[tw_idx++] = TWDR;
        break;
    default: /* NACK or bus error */
        break;
    }
    TWCR = (1 << TWINT) | (1 << TWEN) | (1 << TWSTO);
    tw_done = 1;
}

static uint8_t twi_transfer(uint8_t sla, uint8_t len)
{
    tw_sla = sla;
    tw_len = len;
    tw_idx = 0;
    tw_done = 0;
    TWCR = TW_GO | (1 << TWSTA);
    uint32_t t0 = millis();
    while (!tw_done)
        if (millis() - t0 > 20) {
            TWCR = 0; /* never hang on the bus */
            return 0;
        }
    return 1;
}

static void put_log(void)
{
    for (uint8_t i = 0; i < tw_nlog; i++) {
        put_hex(tw_log[i], 2);
        put(i + 1 < tw_nlog ? ',' : ' ');
    }
    if (!tw_nlog)
        put_str("- ");
    tw_nlog = 0;
}

static void nunchuck_init(void)
{
    tw_nlog = 0;
    tw_buf[0] = 0xF0;
    tw_buf[1] = 0x55;
    twi_transfer(0x52 << 1, 2);
    _delay_ms(1);
    tw_buf[0] = 0xFB;
    tw_buf[1] = 0x00;
    twi_transfer(0x52 << 1, 2);
    put_str("I ");
    put_log();
    put('\n');
}

static void nunchuck_read(void)
{
    tw_nlog = 0;
    tw_buf[0] = 0x00;
    twi_transfer(0x52 << 1, 1);
    _delay_ms(1);
    for (uint8_t i = 0; i < 6; i++)
        tw_buf[i] = 0;
    twi_transfer((0x52 << 1) | 1, 6);
    put_str("R ");
    put_log();
    for (uint8_t i = 0; i < 6; i++)
        put_hex(tw_buf[i], 2);
    put('\n');
}

/* ---- INT1 in low-level mode: it fires for as long as the pin is low and it is enabled ------- */
static volatile uint8_t int1_runs;

ISR(INT1_vect)
{
    if (++int1_runs >= 0x32)
        EIMSK &= ~(1 << INT1);
}

static uint8_t int1_level(uint8_t low_first)
{
    PORTD |= 1 << PD3;
    DDRD |= 1 << PD3;                         /* the pin is an output: the probe drives it */
    EICRA &= ~((1 << ISC11) | (1 << ISC10)); /* low level */
    int1_runs = 0;
    if (low_first)
        PORTD &= ~(1 << PD3);
    EIMSK |= 1 << INT1;
    PORTD &= ~(1 << PD3);
    _delay_ms(2);
    EIMSK &= ~(1 << INT1);
    PORTD |= 1 << PD3; /* high again: a low pin costs simavr a poll on every cycle */
    return int1_runs;
}

static uint16_t adc_read(void)
{
    ADMUX = (1 << REFS0) | NS_IR_ADC_CHANNEL; /* AVcc reference */
    ADCSRA = (1 << ADEN) | (1 << ADSC) | (7 << ADPS0);
    while (ADCSRA & (1 << ADSC))
        ;
    return ADC;
}

int main(void)
{
    common_init();
    DDRB |= 0x0F; /* four servo outputs */
    TCCR1A = 0;
    TCCR1B = (1 << WGM12) | (1 << CS11); /* CTC, /8 */
    OCR1A = 1000;
    TIMSK1 = 1 << OCIE1A;
    DDRD |= 1 << NS_PIN_LIFT_PWM_BIT;
    TCCR0A = (1 << COM0A1) | (1 << WGM01) | (1 << WGM00); /* fast PWM on OC0A */
    TCCR0B = 1 << CS01 | 1 << CS00;                      /* /64: 976 Hz */
    OCR0A = 0;
    PORTC |= (1 << NS_PIN_LIFT_TOP_BIT) | (1 << NS_PIN_LIFT_BOTTOM_BIT); /* pull-ups */
    TWBR = 72; /* 100 kHz */
    sei();
    put_str("B ");
    put_hex(mcusr_at_boot, 2);
    put('\n');
    for (;;) {
        int c = get_wait();
        switch (c) {
        case 'E':
            for (;;)
                put(get_wait());
        case 'I': nunchuck_init(); break;
        case 'R': nunchuck_read(); break;
        case 'A':
            put_str("A ");
            put_hex(adc_read(), 3);
            put('\n');
            break;
        case 'S': {
            uint8_t ch = get_wait() & 3;
            uint16_t us = get_wait() << 8;
            us |= get_wait();
            cli();
            servo_us[ch] = us;
            sei();
            put_str("S\n");
            break;
        }
        case 'P':
            OCR0A = get_wait();
            put_str("P\n");
            break;
        case 'L':
        case 'l':
            if (c == 'L')
                PORTC |= (1 << NS_PIN_LIFT_TOP_BIT) | (1 << NS_PIN_LIFT_BOTTOM_BIT);
            else
                PORTC &= ~((1 << NS_PIN_LIFT_TOP_BIT) | (1 << NS_PIN_LIFT_BOTTOM_BIT));
            _delay_us(10);
            put_str("L ");
            put('0' + ((PINC >> NS_PIN_LIFT_TOP_BIT) & 1));
            put('0' + ((PINC >> NS_PIN_LIFT_BOTTOM_BIT) & 1));
            put('\n');
            break;
        case 'T':
            put_str("T ");
            put_hex(millis(), 8);
            put('\n');
            break;
        case 'X': {
            uint8_t a = int1_level(1);
            uint8_t b = int1_level(0);
            put_str("X ");
            put_hex(a, 2);
            put(' ');
            put_hex(b, 2);
            put('\n');
            break;
        }
        case 'W':
            wdt_enable(WDTO_15MS);
            for (;;)
                ;
        }
    }
}
