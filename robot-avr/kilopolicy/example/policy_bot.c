/*
 * policy_bot.c: a kilolib bot that runs an exported swarm policy.
 *
 * Build with build.sh beside this file (the one build line; it says what it needs):
 *   cargo xtask avr-build && KILOLIB=$HOME/kilolib ./build.sh   # then flash policy_bot.hex
 *
 * Without CFLAGS=-DKP_POLICY_IN_REGION the policy is compiled in from policy.h; with it, the bot
 * reads the image flashed separately at KP_POLICY_REGION_ADDR (policy.hex), so one bot
 * binary runs any policy. With CFLAGS=-DKP_STORED_RATES the schedule is sized for the
 * turn rate and forward speed the robot stores in EEPROM 0xC0 and 0xC1 (kp_set_rates).
 */
#include <kilolib.h>
#include <avr/interrupt.h>
#include <avr/eeprom.h>
#include <stddef.h>
#include <string.h>
#include "kilopolicy.h"
#ifndef KP_POLICY_IN_REGION
#include "policy.h"
#endif

/* message_rx runs in kilolib's receive interrupt: queue there, hand over in loop(). A slot is
 * written only while it is outside [rx_tail, rx_head), so copying it needs no masking; the
 * barriers keep the copy before the index update that publishes (or frees) it. */
#define RX_QUEUE 4 /* a power of two */
#define BARRIER() __asm__ __volatile__("" ::: "memory")
static struct {
    kp_message_t msg;
    uint8_t distance_mm;
} rx_queue[RX_QUEUE];
static volatile uint8_t rx_head, rx_tail;

static message_t tx_message;
static volatile uint8_t tx_ready;

static void on_message(message_t *msg, distance_measurement_t *d) {
    uint8_t head = rx_head;
    uint8_t next = (uint8_t)((head + 1) & (RX_QUEUE - 1));
    if (next == rx_tail)
        return; /* full: drop, as a busy channel would */
    memcpy(&rx_queue[head].msg, msg, sizeof(kp_message_t));
    rx_queue[head].distance_mm = estimate_distance(d);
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
        .straight_left = kilo_straight_left,
        .straight_right = kilo_straight_right,
    };
#ifdef KP_POLICY_IN_REGION
    kp_init_from_region(&config);
#else
    kp_init(kpol_policy, KPOL_POLICY_LEN, &config);
#endif
#ifdef KP_STORED_RATES
    /* The robot's own speeds from EEPROM (an erased 0xFF keeps the nominal schedule). */
    kp_set_rates(eeprom_read_byte((const uint8_t *)0xC0), eeprom_read_byte((const uint8_t *)0xC1));
#endif
    spinup_motors();
}

static void loop(void) {
    uint8_t tail;
    while ((tail = rx_tail) != rx_head) {
        BARRIER();
        kp_message_rx(&rx_queue[tail].msg, rx_queue[tail].distance_mm);
        BARRIER();
        rx_tail = (uint8_t)((tail + 1) & (RX_QUEUE - 1));
    }
    /* kilo_ticks is 4 bytes the Timer0 interrupt updates: read it with interrupts masked, or
     * a tick landing mid-read gives a time far off. */
    cli();
    uint32_t now = kilo_ticks;
    sei();
    kp_output_t out;
    kp_step(now, &out);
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
