/*
 * calibrate_bot.c: a kilolib bot that measures its own turn rate and stores it in EEPROM 0xC0,
 * where policy_bot (built with -DKP_STORED_RATES) reads it.
 *
 * Build with build.sh beside this file:
 *   cargo xtask avr-build && KILOLIB=$HOME/kilolib BOT=calibrate_bot ./build.sh
 *
 * Put the robot about 5 cm (centre to centre) from a robot that stands still and transmits,
 * facing it: any robot that finished this program, or one that heard nobody for 10 s (white:
 * it became the reference). Blue: listening; blinking red and green: spinning, left then
 * right; green: measured and stored; red: failed (EEPROM unchanged; move it and run again).
 */
#include <kilolib.h>
#include <avr/interrupt.h>
#include <avr/eeprom.h>
#include <stddef.h>
#include <string.h>
#include "kilopolicy.h"

#define EEPROM_TURN_RATE ((uint8_t *)0xC0)

/* message_rx runs in kilolib's receive interrupt: queue there, hand over in loop() (as in
 * policy_bot.c, with the tick of arrival). */
#define RX_QUEUE 4 /* a power of two */
#define BARRIER() __asm__ __volatile__("" ::: "memory")
static struct {
    kp_message_t msg;
    uint8_t distance_mm;
    uint32_t at;
} rx_queue[RX_QUEUE];
static volatile uint8_t rx_head, rx_tail;

static message_t tx_message;
static volatile uint8_t tx_ready;
static uint8_t stored;

static void on_message(message_t *msg, distance_measurement_t *d) {
    uint8_t head = rx_head;
    uint8_t next = (uint8_t)((head + 1) & (RX_QUEUE - 1));
    if (next == rx_tail)
        return;
    memcpy(&rx_queue[head].msg, msg, sizeof(kp_message_t));
    rx_queue[head].distance_mm = estimate_distance(d);
    rx_queue[head].at = kilo_ticks; /* in the interrupt: no tick can land mid-read */
    BARRIER();
    rx_head = next;
}

static message_t *next_message(void) {
    return tx_ready ? &tx_message : NULL;
}

static void setup(void) {
    kp_config_t config = {
        .robot_id = kilo_uid,
        .seed = rand_hard(),
        .turn_left = kilo_turn_left,
        .turn_right = kilo_turn_right,
    };
    kp_calibrate_init(&config);
}

static void loop(void) {
    uint8_t tail;
    while ((tail = rx_tail) != rx_head) {
        BARRIER();
        kp_calibrate_message_rx(&rx_queue[tail].msg, rx_queue[tail].distance_mm, rx_queue[tail].at);
        BARRIER();
        rx_tail = (uint8_t)((tail + 1) & (RX_QUEUE - 1));
    }
    cli();
    uint32_t now = kilo_ticks;
    sei();
    kp_output_t out;
    uint8_t status = kp_calibrate_step(now, &out);
    set_motors(out.left, out.right);
    set_color(out.color);
    if (status == KP_CALIBRATED && !stored) {
        eeprom_update_byte(EEPROM_TURN_RATE, kp_calibrate_rate());
        stored = 1;
    }
    if (out.message_changed && !tx_ready) {
        cli();
        kp_calibrate_message_tx((kp_message_t *)&tx_message);
        tx_ready = 1;
        sei();
    }
}

int main(void) {
    kilo_init();
    kilo_message_rx = on_message;
    kilo_message_tx = next_message;
    kilo_start(setup, loop);
    return 0;
}
