/*
 * fitl_shim.c: the few libsimavr calls sim-harness needs to run an ATmega328P firmware (the
 * `fitl` build) in the loop, behind plain functions, so the Rust side never depends on the
 * layout of libsimavr's structs. Compiled by sim-harness's build.rs with feature `avr`.
 */
#include <simavr/sim_avr.h>
#include <simavr/sim_hex.h>
#include <stdlib.h>
#include <string.h>

avr_t *fitl_create(uint32_t frequency) {
    avr_t *avr = avr_make_mcu_by_name("atmega328p");
    if (!avr)
        return NULL;
    avr_init(avr);
    avr->frequency = frequency;
    avr->log = 0;
    memset(avr->flash, 0xFF, avr->flashend + 1);
    return avr;
}

/* 0 ok, -1 unreadable, -2 past the end of flash. */
int fitl_load_hex(avr_t *avr, const char *path) {
    ihex_chunk_p chunks = NULL;
    int n = read_ihex_chunks(path, &chunks);
    if (n <= 0)
        return -1;
    for (int i = 0; i < n; i++) {
        if (chunks[i].baseaddr + chunks[i].size > avr->flashend + 1) {
            free_ihex_chunks(chunks);
            return -2;
        }
        memcpy(avr->flash + chunks[i].baseaddr, chunks[i].data, chunks[i].size);
    }
    free_ihex_chunks(chunks);
    return 0;
}

/* 0 ok, -2 past the end of flash. */
int fitl_write_flash(avr_t *avr, uint32_t addr, const uint8_t *bytes, uint32_t len) {
    if (addr + len > avr->flashend + 1)
        return -2;
    memcpy(avr->flash + addr, bytes, len);
    return 0;
}

/* Data space (registers, I/O, SRAM) as the firmware sees it; `len` gets its size. */
uint8_t *fitl_data(avr_t *avr, uint32_t *len) {
    *len = avr->ramend + 1;
    return avr->data;
}

/* Runs until data[addr] == value (0), `max_cycles` more cycles pass (1) or the core stops
 * or crashes (2). */
int fitl_run_until(avr_t *avr, uint16_t addr, uint8_t value, uint64_t max_cycles) {
    avr_cycle_count_t limit = avr->cycle + max_cycles;
    while (avr->data[addr] != value) {
        if (avr->cycle >= limit)
            return 1;
        int state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed)
            return 2;
    }
    return 0;
}

uint64_t fitl_cycles(avr_t *avr) { return avr->cycle; }

void fitl_destroy(avr_t *avr) {
    if (!avr)
        return;
    avr_terminate(avr);
    free(avr);
}
