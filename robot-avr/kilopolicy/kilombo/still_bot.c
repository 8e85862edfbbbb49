/*
 * still_bot.c: the "still" baseline for Kilombo. Every robot keeps its motors off for the
 * whole run, so the graph task's edges at the end are those of the random start, and in the
 * localization task a robot is localized exactly when it starts within range of the target.
 * It transmits a message (the project's payload, beacon.h) twice a second, so the channel
 * carries the same traffic as a policy run. With "targetBeacon" set, that robot is the
 * target beacon (beacon.h).
 *
 * Build (Kilombo installed as for policy_bot.c; no kilopolicy library needed):
 *   gcc -std=c99 -O2 -I/usr/local/include still_bot.c -lheadless -ljansson -lm -o /tmp/still_bot
 * Run it through kilombo_eval.py, which gives every seed its own start file.
 */
#include <kilombo.h>
#ifndef SIMULATOR
#error "still_bot.c is a Kilombo bot"
#endif
#include <jansson.h>
#include "beacon.h"

typedef struct {
    message_t tx;
    uint8_t is_beacon, localized;
} USERDATA;

REGISTER_USERDATA(USERDATA)

/* Kilombo delivers a message only within "commsRadius" (70 mm, the policies' target range),
 * so hearing the beacon at all means it is in range, as the policy library decides. */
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
    set_motors(0, 0);
}

static void loop(void) {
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
