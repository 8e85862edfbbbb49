/*
 * policy_bot.c: a Kilombo bot that runs an exported swarm policy, every simulated robot with
 * its own state (kp_robot_t in Kilombo's USERDATA) through libkilopolicy_host.a.
 *
 * Build (Kilombo installed: kilombo.h and libheadless/libsim under /usr/local; with GCC 10 or
 * later configure Kilombo with -DCMAKE_C_FLAGS=-fcommon), from this folder, with policy.h
 * from `host-trainer export ... --c-header` or a shipped one:
 *   cargo build --release -p kilopolicy-host     # target/release/libkilopolicy_host.a
 *   cp ../../../policies/graph-6-robot.h policy.h
 *   gcc -std=c99 -O2 -I/usr/local/include -I../include -I. policy_bot.c \
 *       ../../../target/release/libkilopolicy_host.a -lheadless -ljansson -lm -lpthread -ldl \
 *       -o policy_bot
 *   ./policy_bot                                 # reads kilombo.json, writes simstates.json
 * For the window, link -lsim -lSDL instead of -lheadless and set "GUI" : 1 in kilombo.json.
 *
 * What Kilombo shows: the bot-info string (id, fault, neighbours, colour, motors) and, in the
 * JSON state file, {"fault", "neighbours", "color", "left", "right"} per robot.
 * For a real Kilobot build ../example/policy_bot.c (kilolib calls message_rx from an
 * interrupt there; Kilombo calls it from its simulation loop, so this bot hands messages
 * straight to the library).
 */
#include <kilombo.h>
#ifndef SIMULATOR /* kilombo.h defines it on the host */
#error "policy_bot.c is the Kilombo bot: build ../example/policy_bot.c for a Kilobot"
#endif
#include <jansson.h>
#include <stdio.h>
#include <string.h>
#include "kilopolicy.h"
#include "policy.h"

typedef struct {
    kp_robot_t robot;   /* the library's state for this robot */
    message_t tx;       /* what this robot transmits */
    uint8_t has_tx;
    kp_output_t out;    /* the last step's motors and colour */
} USERDATA;

REGISTER_USERDATA(USERDATA)

static void message_rx(message_t *msg, distance_measurement_t *d) {
    kp_robot_message_rx(&mydata->robot, (const kp_message_t *)msg, estimate_distance(d));
}

static message_t *message_tx(void) {
    return mydata->has_tx ? &mydata->tx : NULL;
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
    kp_robot_init(&mydata->robot, kpol_policy, KPOL_POLICY_LEN, &config);
    /* Kilombo moves every robot at its "turnRate" and "speed" (13 deg/s and 7 mm/s unless
     * kilombo.json says otherwise): the schedule is sized for them, as a Kilobot sizes it
     * from the rates it stores in EEPROM. */
    kp_robot_set_rates(&mydata->robot, (uint8_t)(simparams->turn_rate + 0.5),
                       (uint8_t)(simparams->speed * 10.0 + 0.5));
    kp_robot_message_tx(&mydata->robot, (kp_message_t *)&mydata->tx);
    mydata->has_tx = 1;
    memset(&mydata->out, 0, sizeof mydata->out);
    spinup_motors();
}

static void loop(void) {
    kp_robot_step(&mydata->robot, kilo_ticks, &mydata->out);
    set_motors(mydata->out.left, mydata->out.right);
    set_color(mydata->out.color);
    if (mydata->out.message_changed)
        kp_robot_message_tx(&mydata->robot, (kp_message_t *)&mydata->tx);
}

static char botinfo_buffer[200];

static char *botinfo(void) {
    uint8_t c = mydata->out.color;
    snprintf(botinfo_buffer, sizeof botinfo_buffer,
             "id %u  fault %u  neighbours %u  colour rgb(%u,%u,%u)  motors %u %u", kilo_uid,
             kp_robot_status(&mydata->robot), kp_robot_neighbours(&mydata->robot), c & 3,
             (c >> 2) & 3, (c >> 4) & 3, mydata->out.left, mydata->out.right);
    return botinfo_buffer;
}

static json_t *json_state(void) {
    json_t *state = json_object();
    json_object_set_new(state, "fault", json_integer(kp_robot_status(&mydata->robot)));
    json_object_set_new(state, "neighbours", json_integer(kp_robot_neighbours(&mydata->robot)));
    json_object_set_new(state, "color", json_integer(mydata->out.color));
    json_object_set_new(state, "left", json_integer(mydata->out.left));
    json_object_set_new(state, "right", json_integer(mydata->out.right));
    return state;
}

int main(void) {
    kilo_init();
    kilo_message_rx = message_rx;
    kilo_message_tx = message_tx;
    SET_CALLBACK(botinfo, botinfo);
    SET_CALLBACK(reset, setup);
    SET_CALLBACK(json_state, json_state);
    kilo_start(setup, loop);
    return 0;
}
