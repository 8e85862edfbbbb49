//! Decoding any bytes as a policy image never panics; a decoded image runs without panicking.
//! Run with `cargo +nightly fuzz run decode` from `fuzz/`.
#![no_main]

use firmware::{Controller, ControllerConfig};
use libfuzzer_sys::fuzz_target;
use policy_format::PolicyView;

fuzz_target!(|data: &[u8]| {
    if let Ok(view) = PolicyView::parse(data) {
        let _ = view.macs();
        let mut robot: Controller<&[u8], 8, 320, 64> = Controller::new(data, ControllerConfig::default());
        for t in 0..64 {
            let _ = robot.step(t * 8);
        }
    }
});
