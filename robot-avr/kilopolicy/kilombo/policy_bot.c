/*
 * policy_bot.c: a Kilombo bot that runs an exported swarm policy, every simulated robot with
 * its own state (kp_robot_t in Kilombo's USERDATA) through libkilopolicy_host.a.
 *
 * Build (Kilombo installed: kilombo.h and libheadless/libsim under /usr/local; with GCC 10 or
 * later configure Kilombo with -DCMAKE_C_FLAGS=-fcommon), from this folder, with policy.h
 * from `host-trainer export ... --c-header` or a shipped one, outside the tracked tree:
 *   cargo build --release -p kilopolicy-host     # target/release/libkilopolicy_host.a
 *   B=/tmp/kp-graph6; mkdir -p $B && cp ../../../policies/graph-6-robot.h $B/policy.h
 *   gcc -std=c99 -O2 -I/usr/local/include -I../include -I$B policy_bot.c \
 *       ../../../target/release/libkilopolicy_host.a -lheadless -ljansson -lm -lpthread -ldl \
 *       -o $B/policy_bot
 *   (cd $B && ./policy_bot -p "$OLDPWD/kilombo.json" -b "$OLDPWD/kilombo_starts.json")
 * (writes endstate.json there).
 * Kilombo writes its state files into the working directory. kilombo_eval.py runs the fair
 * evaluation (non-overlapping random starts per seed, edges at t = 150 s) for this bot and
 * for still_bot.c and random_bot.c.
 * For the window, link -lsim -lSDL instead of -lheadless and set "GUI" : 1 in kilombo.json.
 *
 * What Kilombo shows: the bot-info string (id, fault, neighbours, colour, motors) and, in the
 * JSON state file, {"fault", "neighbours", "color", "left", "right", "localized", "beacon"}
 * per robot. For the localization task, "targetBeacon" : ID in kilombo.json makes robot ID
 * the target beacon (beacon.h); kilombo_eval.py --task localization sets it up.
 * For a real Kilobot build ../example/policy_bot.c (kilolib calls message_rx from an
 * interrupt there; Kilombo calls it from its simulation loop, so this bot hands messages
 * straight to the library).
 */
#include <kilombo.h>
#ifndef SIMULATOR /* kilombo.h defines it on the host */
#error "policy_bot.c is the Kilombo bot: build ../example/policy_bot.c for a Kilobot"
#endif
#include <jansson.h>
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "kilombo/skilobot.h" /* Me(): this robot's own speed and motor constants */
#include "beacon.h"
#include "kilopolicy.h"
#include "policy.h"

typedef struct {
    kp_robot_t robot;   /* the library's state for this robot */
    message_t tx;       /* what this robot transmits */
    uint8_t has_tx;
    kp_output_t out;    /* the last step's motors and colour */
    uint8_t is_beacon;  /* the localization target (beacon.h), not a swarm robot */
} USERDATA;

REGISTER_USERDATA(USERDATA)

static void message_rx(message_t *msg, distance_measurement_t *d) {
    if (mydata->is_beacon)
        return;
    kp_robot_message_rx(&mydata->robot, (const kp_message_t *)msg, estimate_distance(d));
}

static message_t *message_tx(void) {
    return mydata->has_tx ? &mydata->tx : NULL;
}

/* kp_robot_set_rates takes bytes: turn rate in deg/s within 5..180, speed in 0.1 mm/s within
 * 20..250. A value outside is ignored (the schedule stays nominal) and a cast would wrap
 * (speed 30 mm/s -> 300 -> 44), so both are clamped: a robot faster than 25 mm/s or
 * 180 deg/s is planned as if it ran at the limit. */
static uint8_t clamp_rate(double v, double lo, double hi) {
    if (!(v >= lo)) /* also catches NaN */
        return (uint8_t)lo;
    if (v > hi)
        return (uint8_t)hi;
    return (uint8_t)lround(v);
}

/* Kilombo draws each robot's speed and motor constants once, in new_kilobot (speedVariation,
 * turnOffsetVariation, turnSlopeVariation), so a robot's rates are read from its own
 * kilobot struct rather than from the kilombo.json means. The turn rate mirrors set_speeds()
 * in skilobot.c at the duty the library turns with; the library takes one rate for both
 * directions, so it gets the mean of the left-motor and right-motor rates. */
static double motor_rate(uint8_t duty, double offset, double slope) {
    double tr = (duty - offset) / 15 * slope;
    return (tr < 0.5 || tr > 2.0 ? 0 : tr) * simparams->turn_rate;
}

static uint8_t own_turn_rate(void) {
    kilobot *me = Me();
    double left = motor_rate(kilo_turn_left, me->left_motor_offset, me->left_motor_slope);
    double right = motor_rate(kilo_turn_right, me->right_motor_offset, me->right_motor_slope);
    return clamp_rate(0.5 * (left + right), 5, 180);
}

static uint8_t own_speed(void) {
    return clamp_rate(Me()->speed * 10.0, 20, 250);
}

static void setup(void) {
    memset(&mydata->out, 0, sizeof mydata->out);
    mydata->is_beacon = kilo_uid == kb_beacon_uid();
    if (mydata->is_beacon) {
        kb_message(&mydata->tx, kilo_uid, KB_FLAG_TARGET_BEACON);
        mydata->has_tx = 1;
        mydata->out.color = RGB(3, 3, 3);
        set_motors(0, 0);
        set_color(mydata->out.color);
        return;
    }
    kp_config_t config = {
        .robot_id = kilo_uid,
        .seed = rand_hard(),
        .turn_left = kilo_turn_left,
        .turn_right = kilo_turn_right,
        .straight_left = kilo_straight_left,
        .straight_right = kilo_straight_right,
    };
    kp_robot_init(&mydata->robot, kpol_policy, KPOL_POLICY_LEN, &config);
    /* Size the schedule for this robot's own rates, as a Kilobot sizes it from the rates it
     * stores in EEPROM. */
    kp_robot_set_rates(&mydata->robot, own_turn_rate(), own_speed());
    kp_robot_message_tx(&mydata->robot, (kp_message_t *)&mydata->tx);
    mydata->has_tx = 1;
    spinup_motors();
}

static void loop(void) {
    if (mydata->is_beacon)
        return;
    kp_robot_step(&mydata->robot, kilo_ticks, &mydata->out);
    set_motors(mydata->out.left, mydata->out.right);
    set_color(mydata->out.color);
    if (mydata->out.message_changed)
        kp_robot_message_tx(&mydata->robot, (kp_message_t *)&mydata->tx);
}

static char botinfo_buffer[200];

static char *botinfo(void) {
    if (mydata->is_beacon) { /* its kp_robot_t was never initialised */
        snprintf(botinfo_buffer, sizeof botinfo_buffer, "id %u  target beacon", kilo_uid);
        return botinfo_buffer;
    }
    uint8_t c = mydata->out.color;
    snprintf(botinfo_buffer, sizeof botinfo_buffer,
             "id %u  fault %u  neighbours %u  colour rgb(%u,%u,%u)  motors %u %u", kilo_uid,
             kp_robot_status(&mydata->robot), kp_robot_neighbours(&mydata->robot), c & 3,
             (c >> 2) & 3, (c >> 4) & 3, mydata->out.left, mydata->out.right);
    return botinfo_buffer;
}

static json_t *json_state(void) {
    json_t *state = json_object();
    int robot = !mydata->is_beacon; /* a beacon's kp_robot_t was never initialised */
    json_object_set_new(state, "fault", json_integer(robot ? kp_robot_status(&mydata->robot) : 0));
    json_object_set_new(state, "neighbours",
                        json_integer(robot ? kp_robot_neighbours(&mydata->robot) : 0));
    json_object_set_new(state, "color", json_integer(mydata->out.color));
    json_object_set_new(state, "left", json_integer(mydata->out.left));
    json_object_set_new(state, "right", json_integer(mydata->out.right));
    /* The library's latch as it broadcasts it (localization; always 0 in the graph task). */
    json_object_set_new(state, "localized",
                        json_integer(robot && (mydata->tx.data[2] & KB_FLAG_LOCALIZED)));
    json_object_set_new(state, "beacon", json_integer(!robot));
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
