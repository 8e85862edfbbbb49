/*
 * calibrate_bot.c: the turn-rate self-calibration (../example/calibrate_bot.c on a Kilobot) in
 * Kilombo, through libkilopolicy_host.a's kp_robot_calibrate_* calls: Kilombo's own motion
 * model (pivots on its rear legs) and distance model check the procedure.
 *
 * Build from this folder (Kilombo installed as for policy_bot.c):
 *   cargo build --release -p kilopolicy-host
 *   gcc -std=c99 -O2 -I/usr/local/include -I../include calibrate_bot.c \
 *       ../../../target/release/libkilopolicy_host.a -lheadless -ljansson -lm -lpthread -ldl \
 *       -o calibrate_bot
 *   ./calibrate_bot -p calibrate.json -b calibrate_positions.json
 * The positions file sets the placement the procedure asks for: robot 1 40 mm from robot 0,
 * facing it (without -b, calibrate.json's "rline" puts them 50 mm apart, which works too).
 *
 * Robot 0 is switched on first: it hears nobody, becomes the reference and transmits. Every
 * other robot is switched on 15 s later and calibrates beside it. Each prints its outcome
 * and measured rate once, beside Kilombo's "turnRate" (what an ideal measurement gives).
 */
#include <kilombo.h>
#ifndef SIMULATOR
#error "this is the Kilombo bot: build ../example/calibrate_bot.c for a Kilobot"
#endif
#include <jansson.h>
#include <stdio.h>
#include <string.h>
#include "kilopolicy.h"

#define SWITCH_ON_TICKS 465 /* 15 s: the operator switches the others on after the reference */

typedef struct {
    kp_calibrator_t cal;
    message_t tx;
    uint8_t has_tx, started, status, reported;
    kp_output_t out;
} USERDATA;

REGISTER_USERDATA(USERDATA)

static void message_rx(message_t *msg, distance_measurement_t *d) {
    if (mydata->started)
        kp_robot_calibrate_message_rx(&mydata->cal, (const kp_message_t *)msg,
                                      estimate_distance(d), kilo_ticks);
}

static message_t *message_tx(void) {
    return mydata->has_tx ? &mydata->tx : NULL;
}

static void setup(void) {
    memset(&mydata->out, 0, sizeof mydata->out);
    mydata->has_tx = mydata->started = mydata->status = mydata->reported = 0;
}

static void start(void) {
    kp_config_t config = {
        .robot_id = kilo_uid,
        .seed = rand_hard(),
        .turn_left = kilo_turn_left,
        .turn_right = kilo_turn_right,
    };
    kp_robot_calibrate_init(&mydata->cal, &config);
    mydata->started = 1;
}

static void loop(void) {
    if (!mydata->started) {
        if (kilo_uid == 0 || kilo_ticks >= SWITCH_ON_TICKS)
            start();
        return;
    }
    mydata->status = kp_robot_calibrate_step(&mydata->cal, kilo_ticks, &mydata->out);
    set_motors(mydata->out.left, mydata->out.right);
    set_color(mydata->out.color);
    if (mydata->out.message_changed && !mydata->has_tx)
        mydata->has_tx = kp_robot_calibrate_message_tx(&mydata->cal, (kp_message_t *)&mydata->tx);
    if (mydata->status != KP_CALIBRATING && !mydata->reported) {
        static const char *names[] = {"running", "measured", "reference", "failed"};
        printf("robot %u: %s at %.0f s", kilo_uid, names[mydata->status & 3], kilo_ticks / 31.0);
        /* Only a measured robot has a rate (the call gives 255 otherwise). */
        if (mydata->status == KP_CALIBRATED)
            printf(", rate %u deg/s", kp_robot_calibrate_rate(&mydata->cal));
        printf(" (Kilombo turnRate %.1f)\n", simparams->turn_rate);
        mydata->reported = 1;
    }
}

static json_t *json_state(void) {
    json_t *state = json_object();
    json_object_set_new(state, "status", json_integer(mydata->status));
    json_object_set_new(state, "rate", json_integer(kp_robot_calibrate_rate(&mydata->cal)));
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
