/* Nightstand board: safe outputs, then the main loop (every task non-blocking). */
#include <avr/interrupt.h>
#include <avr/sleep.h>

#include "../common/ns_proto.h"
#include "../core/board.h"
#include "../core/link.h"
#include "../core/nightstand.h"
#include "../hal/hal.h"
#include "hal_avr.h"

__attribute__((OS_main)) int main(void)
{
    hal_nightstand_safe();
    hal_common_init();
    hal_nightstand_init();
    sei();
    board_boot(NS_BOARD_KIND_NIGHTSTAND);
    nightstand_init(hal_millis());
    /* Idle sleep (SM = 0) between passes: the timers, the UART, the TWI and the watchdog keep
     * running and every interrupt ends it.  A pass has nothing to do before the next tick
     * (1.024 ms) or interrupt: the tasks run on the millisecond clock, the UART and the TWI
     * are interrupt-driven, and the IR's ADC result (polled) waits at most a tick.  A
     * simulated core skips the idle cycles instead of executing the loop round them. */
    SMCR = _BV(SE);
    for (;;) {
        uint32_t t0 = hal_micros();
        uint16_t now;
        hal_wdt_kick();
        link_poll();
        now = (uint16_t)hal_millis();
        nightstand_poll(now);
        board_poll(now);
        board_loop_time(hal_micros() - t0);
        hal_idle((uint8_t)now);
    }
}
