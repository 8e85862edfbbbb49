/*
 * beacon.h: the localization task's target beacon for the Kilombo bots (policy_bot.c,
 * still_bot.c, random_bot.c). Kilombo runs one program for every robot, so the beacon is a
 * role, not a separate binary: the robot whose kilo_uid equals the settings file's
 * "targetBeacon" (absent or negative: no beacon, the graph task) sits still and broadcasts
 * the beacon message; every other robot runs its bot as usual.
 *
 * The message is the project's payload (firmware/src/message.rs): data[0..2] sender id (LE),
 * data[2] flags, type NORMAL, and kilolib's CRC-16 over the first 10 bytes. Kilombo's
 * message_crc() returns 0, and the policy library drops a message whose CRC is wrong, so the
 * CRC is computed here.
 */
#ifndef KILOMBO_BEACON_H
#define KILOMBO_BEACON_H

#include <jansson.h>
#include <string.h>
#include <kilombo.h>

#define KB_FLAG_LOCALIZED 0x01     /* sender has latched "target found" */
#define KB_FLAG_TARGET_BEACON 0x04 /* sender is the target beacon */

/* avr-libc's _crc_ccitt_update (CRC-16/MCRF4XX), as kilolib's message_crc on a Kilobot. */
static inline uint16_t kb_message_crc(const message_t *msg) {
    const uint8_t *b = (const uint8_t *)msg;
    uint16_t crc = 0xFFFF;
    for (int i = 0; i < 10; i++) {
        uint8_t d = b[i] ^ (uint8_t)crc;
        d ^= (uint8_t)(d << 4);
        crc = ((uint16_t)((uint16_t)d << 8) | (crc >> 8)) ^ (uint8_t)(d >> 4) ^ (uint16_t)((uint16_t)d << 3);
    }
    return crc;
}

/* A project message from `sender` with `flags`. */
static inline void kb_message(message_t *msg, uint16_t sender, uint8_t flags) {
    memset(msg, 0, sizeof *msg);
    msg->data[0] = sender & 0xFF;
    msg->data[1] = sender >> 8;
    msg->data[2] = flags;
    msg->type = NORMAL;
    msg->crc = kb_message_crc(msg);
}

/* Whether `msg` is a valid beacon message. */
static inline int kb_is_beacon(const message_t *msg) {
    return msg->type == NORMAL && msg->crc == kb_message_crc(msg) &&
           (msg->data[2] & KB_FLAG_TARGET_BEACON);
}

/* The beacon's kilo_uid from the settings file, or -1. Read from the parsed JSON directly:
 * get_int_param() would print a warning for every graph run, which has no beacon. */
static inline int kb_beacon_uid(void) {
    json_t *v = json_object_get(simparams->root, "targetBeacon");
    return json_is_integer(v) ? (int)json_integer_value(v) : -1;
}

#endif
