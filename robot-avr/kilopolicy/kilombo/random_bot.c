/*
 * random_bot.c: the "random walk" baseline for Kilombo. Every 2 s each robot picks one of
 * turn left, turn right or go straight, uniformly, with kilolib's calibrated duties, so it
 * moves at Kilombo's "turnRate" and "speed" as a policy robot does. Messages, the beacon
 * role and the localized latch as still_bot.c.
 *
 * Build (Kilombo installed as for policy_bot.c):
 *   gcc -std=c99 -O2 -I/usr/local/include random_bot.c -lheadless -ljansson -lm -o /tmp/random_bot
 * Run it through kilombo_eval.py.
 */
#include <kilombo.h>
#ifndef SIMULATOR
#error "random_bot.c is a Kilombo bot"
#endif
#include <jansson.h>
#include "beacon.h"

#define SEGMENT_TICKS 62 /* 2 s at 31 ticks/s */

typedef struct {
    message_t tx;
    uint32_t next_ticks;
    uint8_t is_beacon, localized;
} USERDATA;

REGISTER_USERDATA(USERDATA)

/* In range whenever heard: see still_bot.c. */
static void message_rx(message_t *msg, distance_measurement_t *d) {
    (void)d;
    if (!mydata->is_beacon && kb_is_beacon(msg) && !mydata->localized) {
        mydata->localized = 1;
        kb_message(&mydata->tx, kilo_uid, KB_FLAG_LOCALIZED);
    }
}

static message_t *message_tx(void) {
    return &mydata->tx;
}

static void setup(void) {
    mydata->is_beacon = kilo_uid == kb_beacon_uid();
    mydata->localized = 0;
    kb_message(&mydata->tx, kilo_uid, mydata->is_beacon ? KB_FLAG_TARGET_BEACON : 0);
    mydata->next_ticks = 0;
    set_motors(0, 0);
    if (!mydata->is_beacon)
        spinup_motors();
}

static void loop(void) {
    if (mydata->is_beacon || kilo_ticks < mydata->next_ticks)
        return;
    mydata->next_ticks += SEGMENT_TICKS;
    /* rand_hard() draws from Kilombo's rand(), seeded by "randSeed": a seed replays the same
     * walk. Rejection keeps the three choices equally likely (256 is not a multiple of 3). */
    uint8_t r;
    do
        r = rand_hard();
    while (r >= 255);
    switch (r % 3) {
    case 0: set_motors(kilo_turn_left, 0); break;
    case 1: set_motors(0, kilo_turn_right); break;
    default: set_motors(kilo_straight_left, kilo_straight_right); break;
    }
}

static json_t *json_state(void) {
    json_t *state = json_object();
    json_object_set_new(state, "localized", json_integer(mydata->localized));
    json_object_set_new(state, "beacon", json_integer(mydata->is_beacon));
    return state;
}

int main(void) {
    kilo_init();
    kilo_message_rx = message_rx;
    kilo_message_tx = message_tx;
    SET_CALLBACK(reset, setup);
    SET_CALLBACK(json_state, json_state);
    kilo_start(setup, loop);
    return 0;
}
