/*
 * LINK-TEST STAND-IN for kilolib. Not kilolib: every definition below is trivial. It exists
 * so CI can link example/policy_bot.c with libkilopolicy.a and measure their size without
 * downloading kilolib. See kilolib.h beside it.
 */
#include "kilolib.h"

volatile uint32_t kilo_ticks;
volatile uint16_t kilo_tx_period = 3906;
uint16_t kilo_uid;
uint8_t kilo_turn_left, kilo_turn_right, kilo_straight_left, kilo_straight_right;
message_rx_t kilo_message_rx;
message_tx_t kilo_message_tx;
message_tx_success_t kilo_message_tx_success;

void kilo_init(void) {}

void kilo_start(void (*setup)(void), void (*loop)(void)) {
    setup();
    for (;;)
        loop();
}

uint8_t estimate_distance(const distance_measurement_t *d) {
    return (uint8_t)(d->high_gain > 0 ? 33 + d->high_gain / 16 : 90);
}

void set_motors(uint8_t left, uint8_t right) {
    (void)left;
    (void)right;
}

void spinup_motors(void) {}

void set_color(uint8_t color) { (void)color; }

uint8_t rand_hard(void) { return 0x5A; }

uint16_t message_crc(const message_t *msg) {
    (void)msg;
    return 0;
}
