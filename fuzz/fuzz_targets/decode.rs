//! Decoding any bytes as a policy image never panics, and what decodes holds together: the
//! summary (what `inspect` prints) agrees with the parser, the image as HEX decodes back to
//! the same bytes when it fits the Kilobot region, and a robot runs it without panicking.
//! Each input is tried as it is and with its last 4 bytes replaced by the CRC of the rest:
//! random changes almost never keep the CRC right, so without the second try the fuzzer
//! would not get past the CRC check to the metadata, layer and inference code behind it.
//! Run with `./run.sh decode` from `fuzz/`.
#![no_main]

use firmware::{Controller, ControllerConfig};
use libfuzzer_sys::fuzz_target;
use policy_format::{crc32_of_store, PolicyView, CRC_LEN};

fuzz_target!(|data: &[u8]| {
    check(data);
    if data.len() >= CRC_LEN {
        let mut fixed = data.to_vec();
        let body = fixed.len() - CRC_LEN;
        let crc = crc32_of_store(&&fixed[..], 0, body);
        fixed[body..].copy_from_slice(&crc.to_le_bytes());
        check(&fixed);
    }
});

fn check(data: &[u8]) {
    let Ok(view) = PolicyView::parse(data) else {
        assert!(policy_files::summary::summarize(data).is_err());
        return;
    };
    // The parser checked the CRC over exactly its own bytes: they parse again, alone.
    let bytes = view.bytes();
    assert!(PolicyView::parse(bytes).is_ok());
    // The host refuses what the robot accepts only for layer scales it cannot use.
    match policy_files::summary::summarize(data) {
        Ok(summary) => {
            assert_eq!(summary.bytes, bytes.len());
            assert_eq!(summary.layers.len(), view.layer_count());
        }
        Err(e) => {
            assert_eq!(e, policy_format::FormatError::MalformedMeta);
            assert!(!policy_files::summary::scales_make_sense(&view));
        }
    }
    if let Ok(text) = policy_files::hex::image_hex(bytes) {
        assert_eq!(policy_files::hex::decode_region(&text).unwrap(), bytes);
    }
    let _ = view.macs();
    let mut robot: Controller<&[u8], 8, 320, 64> =
        Controller::new(data, ControllerConfig::default());
    for t in 0..64 {
        let _ = robot.step(t * 8);
    }
}
