//! The simavr benchmark of the robot's control step with the streaming built-in image
//! ([`robot_avr::STREAMING_IMAGE`]: a frame encoder of 7 codes per frame, then 32 → 16 → 2);
//! otherwise `bench`. Prints one machine-readable line of
//! `key=value` fields over UART, then halts: real control steps of the robot's controller
//! (neighbour messages through `on_raw_message`, histogram, history push, int8 inference over
//! the built-in default-size policy), then the same steps again with every dot product timed.
//! The kernel's own check and timing are in the `kernel` binary (both do not fit one image).
#![no_std]
#![no_main]
#![feature(abi_avr_interrupt)]

robot_avr::progmem!(static IMAGE = robot_avr::STREAMING_IMAGE;);

include!("../bench_body.rs");
