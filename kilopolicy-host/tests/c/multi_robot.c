/*
 * multi_robot.c: many robots in one process through kilopolicy.h's kp_robot_* calls, as
 * Kilombo runs them. Driven by tests/multi_robot.rs: argv[1] is a policy image, argv[2] the
 * robot count; stdin holds commands, stdout gets one line per command:
 *   init R ID SEED LEN  ->  init R STATUS          (LEN: bytes of the image to use)
 *   rx R DIST HEX       ->  rx R TAKEN             (HEX: the 12 message bytes)
 *   rates R TURN FWD    ->  rates R               (kp_robot_set_rates)
 *   step R TICKS        ->  step R LEFT RIGHT COLOR CHANGED TXHEX
 * The robots live side by side in one array, so a robot writing past its own state, or any
 * state shared between robots, changes what the others answer.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "kilopolicy.h"

int main(int argc, char **argv) {
    if (argc != 3) {
        fprintf(stderr, "usage: multi_robot IMAGE ROBOTS\n");
        return 2;
    }
    FILE *f = fopen(argv[1], "rb");
    if (!f) {
        fprintf(stderr, "%s: cannot open\n", argv[1]);
        return 2;
    }
    static uint8_t image[65535];
    size_t len = fread(image, 1, sizeof image, f);
    fclose(f);
    int count = atoi(argv[2]);
    if (kp_robot_size() > sizeof(kp_robot_t)) {
        fprintf(stderr, "kp_robot_size() %zu > sizeof(kp_robot_t) %zu\n", kp_robot_size(),
                sizeof(kp_robot_t));
        return 1;
    }
    kp_robot_t *robots = calloc((size_t)count, sizeof(kp_robot_t));
    if (!robots)
        return 2;
    char cmd[16];
    int r;
    while (scanf("%15s %d", cmd, &r) == 2) {
        if (r < 0 || r >= count) {
            fprintf(stderr, "robot %d out of range\n", r);
            return 2;
        }
        kp_robot_t *robot = &robots[r];
        if (strcmp(cmd, "init") == 0) {
            unsigned id, seed, n;
            if (scanf("%u %u %u", &id, &seed, &n) != 3 || n > len)
                return 2;
            kp_config_t config = {.robot_id = (uint16_t)id, .seed = (uint8_t)seed};
            printf("init %d %u\n", r, kp_robot_init(robot, image, (uint16_t)n, &config));
        } else if (strcmp(cmd, "rates") == 0) {
            unsigned turn, forward;
            if (scanf("%u %u", &turn, &forward) != 2)
                return 2;
            kp_robot_set_rates(robot, (uint8_t)turn, (uint8_t)forward);
            printf("rates %d\n", r);
        } else if (strcmp(cmd, "rx") == 0) {
            unsigned dist;
            char hex[25];
            if (scanf("%u %24s", &dist, hex) != 2)
                return 2;
            kp_message_t msg;
            uint8_t *b = (uint8_t *)&msg;
            for (int i = 0; i < 12; i++) {
                unsigned v;
                sscanf(hex + 2 * i, "%2x", &v);
                b[i] = (uint8_t)v;
            }
            printf("rx %d %u\n", r, kp_robot_message_rx(robot, &msg, (uint16_t)dist));
        } else if (strcmp(cmd, "step") == 0) {
            unsigned long ticks;
            if (scanf("%lu", &ticks) != 1)
                return 2;
            kp_output_t out;
            kp_robot_step(robot, (uint32_t)ticks, &out);
            kp_message_t tx;
            kp_robot_message_tx(robot, &tx);
            const uint8_t *b = (const uint8_t *)&tx;
            printf("step %d %u %u %u %u ", r, out.left, out.right, out.color,
                   out.message_changed);
            for (int i = 0; i < 12; i++)
                printf("%02x", b[i]);
            printf("\n");
        } else {
            fprintf(stderr, "unknown command %s\n", cmd);
            return 2;
        }
    }
    free(robots);
    return 0;
}
