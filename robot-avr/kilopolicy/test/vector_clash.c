/*
 * vector_clash.c: a kilolib program that defines one of kilolib's interrupt vectors (its
 * Timer0 clock, as a library built with the Kilobot HAL once did). Linking it against
 * kilolib fails with "multiple definition of `__vector_14'"; `cargo xtask avr-report` checks
 * the link-test stand-in refuses it the same way.
 */
#include <avr/interrupt.h>
#include "kilolib.h"

ISR(TIMER0_COMPA_vect) {}

static void setup(void) {}
static void loop(void) {}

int main(void) {
    kilo_init();
    kilo_start(setup, loop);
    return 0;
}
