/*
 * policy_bot.c: a kilolib bot that runs an exported swarm policy.
 *
 * Build (with kilolib, https://github.com/acornejo/kilolib, built as build/kilolib.a):
 *   host-trainer export --checkpoint runs/.../best.safetensors --out policy.kpol --c-header
 *   cargo xtask avr-build            # writes target/robot/libkilopolicy.a
 *   avr-gcc -mmcu=atmega328p -Os -DF_CPU=8000000 -I$KILOLIB -I../include -I. \
 *       policy_bot.c $KILOLIB/build/kilolib.a ../../../target/robot/libkilopolicy.a \
 *       -Wl,--gc-sections -o policy_bot.elf
 *   avr-objcopy -O ihex -R .eeprom policy_bot.elf policy_bot.hex   # flash with KiloGUI
 *
 * Without -DKP_POLICY_IN_REGION the policy is compiled in from policy.h; with it, the bot
 * reads the image flashed separately at KP_POLICY_REGION_ADDR (policy.hex), so one bot
 * binary runs any policy.
 */
#include <kilolib.h>
#include <avr/interrupt.h>
#include <stddef.h>
#include "kilopolicy.h"
#ifndef KP_POLICY_IN_REGION
#include "policy.h"
#endif

/* message_rx runs in kilolib's receive interrupt: queue there, hand over in loop(). */
#define RX_QUEUE 4
static volatile struct {
    kp_message_t msg;
    uint8_t distance_mm;
} rx_queue[RX_QUEUE];
static volatile uint8_t rx_head, rx_tail;

static message_t tx_message;
static volatile uint8_t tx_ready;

static void on_message(message_t *msg, distance_measurement_t *d) {
    uint8_t next = (uint8_t)((rx_head + 1) % RX_QUEUE);
    if (next == rx_tail)
        return; /* full: drop, as a busy channel would */
    const uint8_t *src = (const uint8_t *)msg;
    volatile uint8_t *dst = (volatile uint8_t *)&rx_queue[rx_head].msg;
    for (uint8_t i = 0; i < sizeof(kp_message_t); i++)
        dst[i] = src[i];
    rx_queue[rx_head].distance_mm = estimate_distance(d);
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
        .straight_left = kilo_straight_left,
        .straight_right = kilo_straight_right,
    };
#ifdef KP_POLICY_IN_REGION
    kp_init_from_region(&config);
#else
    kp_init(kpol_policy, KPOL_POLICY_LEN, &config);
#endif
    spinup_motors();
}

static void loop(void) {
    while (rx_tail != rx_head) {
        kp_message_t msg;
        const volatile uint8_t *src = (const volatile uint8_t *)&rx_queue[rx_tail].msg;
        uint8_t *dst = (uint8_t *)&msg;
        for (uint8_t i = 0; i < sizeof msg; i++)
            dst[i] = src[i];
        uint16_t distance = rx_queue[rx_tail].distance_mm;
        rx_tail = (uint8_t)((rx_tail + 1) % RX_QUEUE);
        kp_message_rx(&msg, distance);
    }
    kp_output_t out;
    kp_step(kilo_ticks, &out);
    set_motors(out.left, out.right);
    set_color(out.color);
    if (out.message_changed) {
        /* kilolib reads tx_message from its transmit interrupt: swap it atomically. */
        cli();
        kp_message_tx((kp_message_t *)&tx_message);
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
