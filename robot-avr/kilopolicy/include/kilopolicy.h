/*
 * kilopolicy.h: the swarm policy firmware core as a C library for kilolib programs.
 *
 * Link libkilopolicy.a (built by `cargo xtask avr-build`, ATmega328P; dense images) or
 * libkilopolicy-streaming.a (the same calls; streaming images too, 1.3 KB more flash) into a
 * kilolib bot (example/build.sh is the build line), or libkilopolicy_host.a (crate kilopolicy-host,
 * `cargo build --release -p kilopolicy-host`) into a host program such as a Kilombo bot.
 * kilolib keeps the hardware (IR, motors, LED, timers); the library keeps the policy: it
 * validates a policy image in program memory, tracks neighbours from received messages,
 * builds the distance histogram and history, runs the int8 network and plans motor phases.
 *
 * Call everything from the main loop (setup()/loop()), never from kilolib's callbacks:
 * message_rx runs inside kilolib's receive interrupt, so queue the message there and hand it
 * to kp_message_rx() from loop(). See example/policy_bot.c.
 *
 * Footprint on the AVR: about 10.3 KB flash for the library, 545 B of RAM for its state plus
 * about 270 B of stack during a control step; with kilolib and a default-size graph policy
 * the example leaves about 2.1 KB below the bootloader (`cargo xtask avr-report` measures
 * all of it). The library defines no interrupt vector and none of kilolib's names.
 */
#ifndef KILOPOLICY_H
#define KILOPOLICY_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Where `host-trainer export --hex` puts a policy, and how many bytes fit (up to 0x7000). */
#define KP_POLICY_REGION_ADDR 0x4800u
#define KP_POLICY_REGION_SIZE 0x2800u

/* Same 12 bytes as kilolib's message_t: data[9], type, crc (pass a message_t * as is). */
typedef struct __attribute__((__packed__)) {
    uint8_t data[9];
    uint8_t type;
    uint16_t crc;
} kp_message_t;

/* Who the robot is; calibration values of 0 (or 0xFF, erased) keep typical duties. */
typedef struct {
    uint16_t robot_id;      /* kilo_uid */
    uint8_t seed;           /* rand_hard(): desynchronises robots switched on together */
    uint8_t turn_left;      /* kilo_turn_left */
    uint8_t turn_right;     /* kilo_turn_right */
    uint8_t straight_left;  /* kilo_straight_left */
    uint8_t straight_right; /* kilo_straight_right */
} kp_config_t;

/* What to do after a step. */
typedef struct {
    uint8_t left;            /* set_motors(left, right) */
    uint8_t right;
    uint8_t color;           /* set_color(color): kilolib's RGB(r, g, b) packing */
    uint8_t message_changed; /* 1: fetch the new message with kp_message_tx() */
} kp_output_t;

/* Sizes the motion schedule for the robot's own speeds (call after kp_init): its turn rate
 * in deg/s (5..180) and forward speed in 0.1 mm/s (20..250). 0 or 0xFF (an erased EEPROM
 * cell) leaves that rate as it is: the nominal 45 deg/s or 10 mm/s after kp_init. A Kilobot that stores them passes
 * eeprom_read_byte(0xC0) and (0xC1); a Kilombo bot its "turnRate" and "speed" x 10. Without
 * the call the schedule stays nominal, and the call's code stays out of the program. */
void kp_set_rates(uint8_t turn_rate_deg_s, uint8_t forward_speed_tenth_mm_s);

/* Fault blink codes (kp_status, kp_init): the controller keeps the motors off and blinks
 * red this many times. */
enum {
    KP_RUNNING = 0,
    KP_FAULT_NO_IMAGE = 1,
    KP_FAULT_BAD_MAGIC = 2,
    KP_FAULT_VERSION = 3,
    KP_FAULT_CRC = 4,
    KP_FAULT_TRUNCATED = 5,
    KP_FAULT_TOO_LARGE = 6,
    KP_FAULT_SHAPES = 7
};

/* Validates the image at `image` (a PROGMEM array of `len` bytes, e.g. kpol_policy from the
 * exporter's --c-header) and starts the controller. Returns KP_RUNNING or a fault code. */
uint8_t kp_init(const uint8_t *image, uint16_t len, const kp_config_t *config);

#if defined(__AVR__)
/* As kp_init, for the image flashed at KP_POLICY_REGION_ADDR (the exporter's --hex). */
uint8_t kp_init_from_region(const kp_config_t *config);
#endif

/* KP_RUNNING, or the fault code. */
uint8_t kp_status(void);

/* Neighbours the robot currently knows (debugging output; the robot shows them on its LED). */
uint8_t kp_neighbours(void);

/* A received message and estimate_distance()'s result in mm. Returns 1 when it was a valid
 * neighbour message, 0 when ignored (bad CRC, another message type, our own, NULL). */
uint8_t kp_message_rx(const kp_message_t *msg, uint16_t distance_mm);

/* One pass of the main loop at `kilo_ticks`: fills `out`. */
void kp_step(uint32_t kilo_ticks, kp_output_t *out);

/* Copies the message to transmit, CRC filled (kilolib's message_crc is not needed). */
void kp_message_tx(kp_message_t *out);

/*
 * Turn-rate self-calibration (example/calibrate_bot.c): the robot spins both ways beside a
 * robot that stands still and transmits (the reference, about 5 cm away, facing it), times
 * the troughs of the reference's distance (its centre circles the pivot leg) and gives
 * its mean turn rate for EEPROM 0xC0, which kp_set_rates then reads. A robot that hears
 * nobody within 10 s becomes a reference; a finished one stands still and transmits, so the
 * next robot can calibrate beside it. Takes 1 to 5 minutes; state apart from the policy's
 * (about 900 B of RAM, only in a program that calls these).
 */
enum {
    KP_CALIBRATING = 0,
    KP_CALIBRATED = 1, /* kp_calibrate_rate() holds the rate */
    KP_CALIBRATION_REFERENCE = 2,
    KP_CALIBRATION_FAILED = 3
};
#if defined(__AVR__)
void kp_calibrate_init(const kp_config_t *config);
/* A received message, estimate_distance()'s result and kilo_ticks when it arrived. */
void kp_calibrate_message_rx(const kp_message_t *msg, uint16_t distance_mm, uint32_t kilo_ticks);
/* One pass of the main loop: fills `out`, returns KP_CALIBRATING or how it ended. */
uint8_t kp_calibrate_step(uint32_t kilo_ticks, kp_output_t *out);
/* The measured turn rate, deg/s (0xFF until measured). */
uint8_t kp_calibrate_rate(void);
/* 1 and the message to send once done (the next robot's reference); 0 while running. */
uint8_t kp_calibrate_message_tx(kp_message_t *out);
#endif

#if !defined(__AVR__)
/*
 * Many robots in one process (Kilombo, ARGoS): the same calls with the robot's state in a
 * kp_robot_t that the program owns (Kilombo: a field of USERDATA) and passes to each call.
 * Robots share nothing. The image passed to kp_robot_init is read in place, so it must
 * outlive the robot. The AVR library has only the single-robot calls above: one static
 * robot, whose fixed address keeps its code small.
 */
#define KP_ROBOT_SIZE 1024u
typedef struct {
    union {
        uint8_t bytes[KP_ROBOT_SIZE];
        uint64_t align_u64;
        void *align_ptr;
    } state;
} kp_robot_t;

/* Bytes of state the library uses: at most sizeof(kp_robot_t). */
size_t kp_robot_size(void);

/* kp_init for `robot` (any contents before the call). Returns KP_RUNNING or a fault code;
 * 0xFF for a NULL robot. */
uint8_t kp_robot_init(kp_robot_t *robot, const uint8_t *image, uint16_t len,
                      const kp_config_t *config);
uint8_t kp_robot_status(const kp_robot_t *robot);
/* kp_neighbours for `robot` (for a simulator's display). */
uint8_t kp_robot_neighbours(const kp_robot_t *robot);
uint8_t kp_robot_message_rx(kp_robot_t *robot, const kp_message_t *msg, uint16_t distance_mm);
void kp_robot_step(kp_robot_t *robot, uint32_t kilo_ticks, kp_output_t *out);
void kp_robot_message_tx(const kp_robot_t *robot, kp_message_t *out);
void kp_robot_set_rates(kp_robot_t *robot, uint8_t turn_rate_deg_s,
                        uint8_t forward_speed_tenth_mm_s);

/* The turn-rate self-calibration (the AVR library's kp_calibrate_* above) with its state in
 * a kp_calibrator_t the program owns; kilombo/calibrate_bot.c runs it in Kilombo. */
#define KP_CALIBRATOR_SIZE 1024u
typedef struct {
    union {
        uint8_t bytes[KP_CALIBRATOR_SIZE];
        uint64_t align_u64;
        void *align_ptr;
    } state;
} kp_calibrator_t;
void kp_robot_calibrate_init(kp_calibrator_t *cal, const kp_config_t *config);
void kp_robot_calibrate_message_rx(kp_calibrator_t *cal, const kp_message_t *msg,
                                   uint16_t distance_mm, uint32_t kilo_ticks);
uint8_t kp_robot_calibrate_step(kp_calibrator_t *cal, uint32_t kilo_ticks, kp_output_t *out);
uint8_t kp_robot_calibrate_rate(const kp_calibrator_t *cal);
uint8_t kp_robot_calibrate_message_tx(const kp_calibrator_t *cal, kp_message_t *out);
#endif

#ifdef __cplusplus
}
#endif

#endif /* KILOPOLICY_H */
