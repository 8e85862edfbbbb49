/*
 * kilolib's blank.c (its smallest program), against the stand-in: `cargo xtask avr-report`
 * builds it as kilolib's Makefile builds kilolib's own and checks it is kilolib's size
 * (7,042 B text, 12 B data, 98 B bss).
 */
#include "kilolib.h"

void setup() {}

void loop() {
    set_color(RGB(1, 0, 0));
    delay(100);
    set_color(RGB(0, 1, 0));
    delay(100);
}

int main() {
    kilo_init();
    kilo_start(setup, loop);
    return 0;
}
