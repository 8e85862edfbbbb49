/*
 * LINK-TEST STAND-IN for kilolib's public header. Not kilolib.
 *
 * CI cannot download kilolib, so it builds example/policy_bot.c (with example/build.sh)
 * against this file, which declares the part of kilolib's API the example uses with
 * kilolib's own names and types (kilolib.h, message.h), and links it with
 * kilolib_standin.c: a model of kilolib for the link, not for running (see there). Build
 * real bots against the real kilolib (KILOLIB=... example/build.sh).
 */
#ifndef KILOLIB_STANDIN_H
#define KILOLIB_STANDIN_H

#include <stdint.h>

typedef struct __attribute__((__packed__)) {
    uint8_t data[9];
    uint8_t type;
    uint16_t crc;
} message_t;

typedef struct {
    int16_t low_gain;
    int16_t high_gain;
} distance_measurement_t;

#define RGB(r, g, b) (((r) & 3) | (((g) & 3) << 2) | (((b) & 3) << 4))

typedef void (*message_rx_t)(message_t *, distance_measurement_t *d);
typedef message_t *(*message_tx_t)(void);
typedef void (*message_tx_success_t)(void);

extern volatile uint32_t kilo_ticks;
extern volatile uint16_t kilo_tx_period;
extern uint16_t kilo_uid;
extern uint8_t kilo_turn_left;
extern uint8_t kilo_turn_right;
extern uint8_t kilo_straight_left;
extern uint8_t kilo_straight_right;
extern message_rx_t kilo_message_rx;
extern message_tx_t kilo_message_tx;
extern message_tx_success_t kilo_message_tx_success;

void kilo_init(void);
void kilo_start(void (*setup)(void), void (*loop)(void));
uint8_t estimate_distance(const distance_measurement_t *d);
void delay(uint16_t ms);
void set_motors(uint8_t left, uint8_t right);
void spinup_motors(void);
void set_color(uint8_t color);
uint8_t rand_hard(void);
uint16_t message_crc(const message_t *msg);

#endif
