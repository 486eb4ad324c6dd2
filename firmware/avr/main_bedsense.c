/* Bed board: safe outputs, then the main loop (every task non-blocking). */
#include <avr/interrupt.h>
#include <avr/sleep.h>

#include "../common/ns_proto.h"
#include "../core/bedsense.h"
#include "../core/board.h"
#include "../core/link.h"
#include "../hal/hal.h"
#include "hal_avr.h"

__attribute__((OS_main)) int main(void)
{
    hal_bedsense_safe();
    hal_common_init();
    sei();
    board_boot(NS_BOARD_KIND_BEDSENSE);
    bedsense_init(hal_millis());
    /* Idle sleep (SM = 0) enabled once: the timers, the UART and the watchdog keep running and
     * any interrupt ends it.  A pass has nothing to do between two (the HX711 are polled, the
     * UART and the clock are interrupt-driven), and a simulated core skips the idle cycles
     * instead of executing the loop round them: on a busy machine simavr had fallen to a fifth
     * of real time, and the LOAD_SAMPLE stream with it. */
    SMCR = _BV(SE);
    for (;;) {
        uint32_t t0 = hal_micros();
        uint16_t now;
        hal_wdt_kick();
        link_poll();
        now = (uint16_t)hal_millis();
        bedsense_poll(now);
        board_poll(now);
        board_loop_time(hal_micros() - t0);
        sleep_cpu(); /* idle until the next tick (1.024 ms) or UART byte: nothing to do before */
    }
}
