/*
 * LINK-TEST STAND-IN for kilolib (acornejo/kilolib). Not kilolib: it runs nothing useful.
 * It models what matters when a program links against kilolib:
 *
 * - the same interrupt vectors: WDT_vect, TIMER0_COMPA_vect (kilolib's clock and transmit),
 *   TIMER1_COMPA_vect and ANALOG_COMP_vect, so an object that defines one of them fails to
 *   link here exactly as it does with kilolib (`cargo xtask avr-report` proves it with
 *   test/vector_clash.c);
 * - the same public names (kilolib.h beside this file), so an archive defining one of them
 *   clashes here too;
 * - the same footprint: kilolib's blank.c program, built from kilolib's source with its own
 *   Makefile (avr-gcc 5.4.0, -O3), is 7,042 B of text, 12 B of data and 98 B of bss; the
 *   stand-in's version of that program (standin/blank.c) is padded to exactly those figures
 *   (CODE_PAD, DATA_PAD, BSS_PAD below, kept by the linker because kilo_init reads them), so
 *   the size a program reaches with the stand-in is the size it reaches with kilolib.
 *   `cargo xtask avr-report` checks the three figures on every run. Part of that text is
 *   the libgcc and avr-libc routines kilolib uses (32- and 16-bit division, widening
 *   multiplies, float arithmetic, rand, eeprom_read_byte): runtime_model() and kilo_init pull
 *   the same ones in, so a
 *   library that needs them too gets them for free, as it does beside kilolib.
 *
 * Checked by hand against the real kilolib (acornejo/kilolib at b95fdaf, `make` with
 * Debian's avr-gcc 5.4.0): its blank.c is 7,042 / 12 / 98 B as above, and
 * example/policy_bot.c built by example/build.sh is the same size with kilolib and with this
 * stand-in, to the byte: 25,480 B text + 104 B data with policies/graph-6-robot.h, 26,440 +
 * 104 with policies/localization.h, and 25,806 B in all with -DKP_STORED_RATES and the
 * graph policy; test/vector_clash.c fails against both with "multiple definition of
 * `__vector_14'".
 */
#include <avr/eeprom.h>
#include <avr/interrupt.h>
#include <avr/pgmspace.h>
#include <stdlib.h>
#include "kilolib.h"

/* Bytes that make the stand-in's blank program kilolib's size (see above). */
#define CODE_PAD 4366
#define DATA_PAD 2
#define BSS_PAD 30

static const uint8_t code_pad[CODE_PAD] PROGMEM = {1};
static volatile uint8_t data_pad[DATA_PAD] = {1};
static volatile uint8_t bss_pad[BSS_PAD];

static void message_rx_dummy(message_t *m, distance_measurement_t *d) {
    (void)m;
    (void)d;
}
static message_t *message_tx_dummy(void) { return 0; }
static void message_tx_success_dummy(void) {}

volatile uint32_t kilo_ticks;
volatile uint16_t kilo_tx_period;
uint16_t kilo_uid;
uint8_t kilo_turn_left, kilo_turn_right, kilo_straight_left, kilo_straight_right;
uint16_t kilo_irhigh[14], kilo_irlow[14];
message_rx_t kilo_message_rx = message_rx_dummy;
message_tx_t kilo_message_tx = message_tx_dummy;
message_tx_success_t kilo_message_tx_success = message_tx_success_dummy;

/* The runtime routines kilolib's blank program links (see the top). */
static void runtime_model(void) {
    volatile uint32_t u32 = kilo_ticks;
    volatile int32_t i32 = (int32_t)kilo_ticks;
    volatile uint16_t u16 = kilo_uid;
    volatile int16_t i16 = (int16_t)kilo_uid;
    volatile float f = (float)u32;
    u32 = u32 / (u16 | 1) + u32 % 7u;
    i32 = i32 / (i16 | 1) + i32 % 5;
    u16 = u16 / (uint16_t)(u16 | 1);
    i16 = i16 / (int16_t)(i16 | 1);
    u32 = (uint32_t)u16 * (uint32_t)u16 + u32 * u16;
    f = (f + 0.5f) * (f - 1.5f) / (f + 2.5f);
    u32 = (uint32_t)f + (uint32_t)(int32_t)f;
    srand(u16);
    u16 = (uint16_t)rand();
}

void kilo_init(void) {
    kilo_tx_period = 3906;
    /* kilolib reads its calibration with avr-libc's eeprom_read_byte, so a program that
     * reads EEPROM too gets the routine for free. */
    kilo_uid = eeprom_read_byte((const uint8_t *)0xB0) | eeprom_read_byte((const uint8_t *)0xB1) << 8;
    runtime_model();
    /* Reading the pads keeps them in the link (--gc-sections drops what nothing reads). */
    uint16_t i = kilo_tx_period;
    bss_pad[i % BSS_PAD] = pgm_read_byte(&code_pad[i % CODE_PAD]) + data_pad[0];
}

void kilo_start(void (*setup)(void), void (*loop)(void)) {
    setup();
    for (;;)
        loop();
}

void delay(uint16_t ms) { (void)ms; }

uint8_t estimate_distance(const distance_measurement_t *d) {
    return (uint8_t)(d->high_gain > 0 ? 33 + d->high_gain / 16 : 90);
}

void set_motors(uint8_t left, uint8_t right) {
    (void)left;
    (void)right;
}

void spinup_motors(void) {}

void set_color(uint8_t color) { (void)color; }

uint8_t rand_hard(void) { return 0x5A; }

uint16_t message_crc(const message_t *msg) {
    (void)msg;
    return 0;
}

/* kilolib's four interrupt vectors. */
ISR(WDT_vect) {}
ISR(TIMER0_COMPA_vect) { kilo_ticks++; }
ISR(TIMER1_COMPA_vect) {}
ISR(ANALOG_COMP_vect) {}
