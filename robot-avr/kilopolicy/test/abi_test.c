/*
 * abi_test.c: exercises libkilopolicy.a through its C header, on the simulated ATmega328P
 * (`cargo xtask avr-report` links it and runs it in simavr). Prints one `key=value` line per
 * check on UART0 and a final `abi_test=PASS|FAIL`, then halts.
 *
 * It needs `policy.h` (a valid default-size policy as kpol_policy / KPOL_POLICY_LEN).
 */
#include <avr/io.h>
#include <avr/interrupt.h>
#include <avr/pgmspace.h>
#include <avr/sleep.h>
#include <util/crc16.h>
#include <stdint.h>
#include <string.h>
#include "kilopolicy.h"
#include "policy.h"

static void put(char c) {
    while (!(UCSR0A & (1 << UDRE0)))
        ;
    UDR0 = c;
}

static void puts_(const char *s) {
    while (*s)
        put(*s++);
}

static void put_u(uint16_t v) {
    char b[6];
    uint8_t n = 0;
    do {
        b[n++] = (char)('0' + v % 10);
        v /= 10;
    } while (v);
    while (n)
        put(b[--n]);
}

static uint8_t failures;

static void check(const char *name, uint16_t got, uint16_t want) {
    puts_(name);
    put('=');
    put_u(got);
    if (got != want) {
        puts_(" want=");
        put_u(want);
        failures++;
    }
    put('\n');
}

/* kilolib's message_crc: _crc_ccitt_update over the first 10 bytes. */
static uint16_t crc_of(const kp_message_t *m) {
    const uint8_t *b = (const uint8_t *)m;
    uint16_t crc = 0xFFFF;
    for (uint8_t i = 0; i < 10; i++)
        crc = _crc_ccitt_update(crc, b[i]);
    return crc;
}

static const kp_config_t config = {.robot_id = 7, .seed = 42};

int main(void) {
    UCSR0B = (1 << TXEN0);

    /* A policy runs; its message is a valid kilolib message from robot 7. */
    check("init_status", kp_init(kpol_policy, KPOL_POLICY_LEN, &config), KP_RUNNING);
    kp_message_t own;
    kp_message_tx(&own);
    check("tx_crc_ok", own.crc == crc_of(&own), 1);
    check("tx_sender", (uint16_t)(own.data[0] | own.data[1] << 8), 7);

    /* Messages: a neighbour's is taken; ours, a corrupted one and NULL are ignored. */
    kp_message_t other = own;
    other.data[0] = 9;
    other.crc = crc_of(&other);
    check("rx_neighbour", kp_message_rx(&other, 50), 1);
    check("neighbours", kp_neighbours(), 1);
    check("rx_own", kp_message_rx(&own, 50), 0);
    kp_message_t corrupt = other;
    corrupt.data[3] ^= 1;
    check("rx_corrupt", kp_message_rx(&corrupt, 50), 0);
    check("rx_null", kp_message_rx(NULL, 50), 0);

    /* Control steps over 40 s of kilo_ticks drive the motors at some point. */
    uint16_t driven = 0;
    kp_output_t out;
    for (uint32_t t = 0; t < 1240; t += 2) {
        kp_message_rx(&other, 50);
        kp_step(t, &out);
        driven += (out.left | out.right) != 0;
    }
    check("steps_driving", driven > 0, 1);
    kp_step(1240, NULL); /* NULL output is allowed */

    /* Bad images (flash cannot be corrupted in place, so a short length and an offset start
     * stand in for truncation and a bad magic) and a missing one stop the motors. */
    check("truncated_status", kp_init(kpol_policy, KPOL_POLICY_LEN - 1, &config),
          KP_FAULT_TRUNCATED);
    /* The fault blinks: red or off, red at some point, never a motor. */
    uint16_t red = 0, other_colour = 0, moving = 0;
    for (uint32_t t = 100; t < 400; t++) {
        kp_step(t, &out);
        red += out.color == 3; /* RGB(3, 0, 0) */
        other_colour += out.color != 3 && out.color != 0;
        moving += (out.left | out.right) != 0;
    }
    check("fault_motors", moving, 0);
    check("fault_blinks_red", red > 0, 1);
    check("fault_other_colours", other_colour, 0);
    check("bad_magic_status", kp_init(kpol_policy + 1, KPOL_POLICY_LEN - 1, &config),
          KP_FAULT_BAD_MAGIC);
    check("status", kp_status(), KP_FAULT_BAD_MAGIC);
    check("missing_status", kp_init(kpol_policy, 0, NULL), KP_FAULT_NO_IMAGE);

    puts_(failures ? "abi_test=FAIL\n" : "abi_test=PASS\n");
    cli();
    sleep_enable();
    sleep_cpu();
    for (;;)
        ;
}
