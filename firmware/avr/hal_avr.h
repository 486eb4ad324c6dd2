/* AVR-only initialisation entry points (not part of the portable HAL). */
#ifndef NS_HAL_AVR_H
#define NS_HAL_AVR_H

#include <stdint.h>

void hal_common_init(void);
void hal_nightstand_safe(void);
void hal_nightstand_init(void);
void hal_bedsense_safe(void);
void hal_idle(uint8_t ms); /* hal_common.c: sleep unless work came in since the pass */

#endif
