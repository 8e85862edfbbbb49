/*
 * avr_probe: runs an ATmega328P flash image in libsimavr and reports what the robot's
 * outputs did, for `cargo xtask avr-test`.
 *
 *   avr_probe [--seconds S] [--kpol FILE] IMAGE.hex [MORE.hex ...]
 *
 * Each .hex is loaded into flash at its own addresses (the firmware HEX, a policy HEX, or
 * the combined one: exactly the files a user flashes). --kpol FILE writes a raw policy image
 * at the policy region (0x4800) instead; --erase-region fills the region with 0xFF (erased
 * flash), which is also what flash holds where no file wrote. The program then runs for S
 * simulated seconds (default 3) and samples, every 1024 cycles, the motor PWM compare
 * registers (OCR2A left, OCR2B right) and the LED's port-direction bits (kilolib drives the
 * RGB LED by switching pins between input and output). One line of key=value goes to stdout.
 *
 * It reads no ELF (elf_firmware_t's size depends on how libsimavr was configured), only the
 * HEX files through sim_hex.h, so it depends on nothing but libsimavr's stable entry points.
 */
#include <simavr/sim_avr.h>
#include <simavr/sim_hex.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define POLICY_ADDR 0x4800u
#define POLICY_END 0x7000u
#define OCR2A 0xB3
#define OCR2B 0xB4
#define DDRC 0x27
#define DDRD 0x2A

static int load_hex(avr_t *avr, const char *path) {
    ihex_chunk_p chunks = NULL;
    int n = read_ihex_chunks(path, &chunks);
    if (n <= 0) {
        fprintf(stderr, "avr_probe: %s: not a readable Intel HEX file\n", path);
        return -1;
    }
    for (int i = 0; i < n; i++) {
        uint32_t end = chunks[i].baseaddr + chunks[i].size;
        if (end > avr->flashend + 1) {
            fprintf(stderr, "avr_probe: %s: data up to 0x%x is past the end of flash\n", path,
                    end);
            free_ihex_chunks(chunks);
            return -1;
        }
        memcpy(avr->flash + chunks[i].baseaddr, chunks[i].data, chunks[i].size);
    }
    free_ihex_chunks(chunks);
    return 0;
}

static int load_kpol(avr_t *avr, const char *path) {
    FILE *f = fopen(path, "rb");
    if (!f) {
        fprintf(stderr, "avr_probe: %s: cannot open\n", path);
        return -1;
    }
    size_t cap = POLICY_END - POLICY_ADDR;
    size_t n = fread(avr->flash + POLICY_ADDR, 1, cap, f);
    int more = fgetc(f) != EOF;
    fclose(f);
    if (more) {
        /* Keep the first `cap` bytes: the firmware must reject the truncated image. */
        fprintf(stderr, "avr_probe: %s: larger than the policy region, truncated to %zu bytes\n",
                path, n);
    }
    return 0;
}

int main(int argc, char **argv) {
    double seconds = 3.0;
    const char *kpol = NULL;
    int erase = 0;
    const char *hexes[8];
    int nhex = 0;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--seconds") && i + 1 < argc) {
            seconds = atof(argv[++i]);
        } else if (!strcmp(argv[i], "--kpol") && i + 1 < argc) {
            kpol = argv[++i];
        } else if (!strcmp(argv[i], "--erase-region")) {
            erase = 1;
        } else if (argv[i][0] != '-' && nhex < 8) {
            hexes[nhex++] = argv[i];
        } else {
            fprintf(stderr, "usage: avr_probe [--seconds S] [--kpol FILE] [--erase-region] "
                            "IMAGE.hex...\n");
            return 2;
        }
    }
    if (nhex == 0) {
        fprintf(stderr, "avr_probe: no .hex file given\n");
        return 2;
    }
    avr_t *avr = avr_make_mcu_by_name("atmega328p");
    if (!avr) {
        fprintf(stderr, "avr_probe: libsimavr has no atmega328p core\n");
        return 2;
    }
    avr_init(avr);
    avr->frequency = 8000000;
    avr->log = 0;
    memset(avr->flash, 0xFF, avr->flashend + 1);
    for (int i = 0; i < nhex; i++) {
        if (load_hex(avr, hexes[i]))
            return 2;
    }
    if (erase)
        memset(avr->flash + POLICY_ADDR, 0xFF, POLICY_END - POLICY_ADDR);
    if (kpol && load_kpol(avr, kpol))
        return 2;

    avr_cycle_count_t limit = (avr_cycle_count_t)(seconds * avr->frequency);
    avr_cycle_count_t next = 0;
    unsigned long samples = 0, motors_on = 0, red = 0, green = 0, blue = 0;
    unsigned max_left = 0, max_right = 0;
    int state = cpu_Running;
    while (avr->cycle < limit) {
        state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed)
            break;
        if (avr->cycle >= next) {
            next = avr->cycle + 1024;
            unsigned left = avr->data[OCR2A], right = avr->data[OCR2B];
            uint8_t ddrc = avr->data[DDRC], ddrd = avr->data[DDRD];
            samples++;
            motors_on += (left | right) != 0;
            max_left = left > max_left ? left : max_left;
            max_right = right > max_right ? right : max_right;
            red += (ddrd & 0x30) != 0;
            green += (ddrc & 0x0C) != 0;
            blue += (ddrc & 0x30) != 0;
        }
    }
    const char *how = state == cpu_Crashed ? "crashed" : state == cpu_Done ? "done" : "running";
    printf("samples=%lu motors_on=%lu max_left=%u max_right=%u red_on=%lu green_on=%lu "
           "blue_on=%lu cycles=%llu state=%s\n",
           samples, motors_on, max_left, max_right, red, green, blue,
           (unsigned long long)avr->cycle, how);
    return 0;
}
