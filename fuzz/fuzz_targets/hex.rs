//! Any text as Intel HEX: parsing never panics, and what parses writes back to an equal
//! memory; a policy HEX that decodes is its image at the policy region, nothing more, and the
//! HEX `export` would write for that image decodes to the same bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use policy_files::hex::{self, Memory};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(memory) = Memory::parse(text) {
        let written = memory.to_hex();
        let again = Memory::parse(&written).expect("a written HEX parses");
        assert_eq!(again, memory);
        assert_eq!(again.to_hex(), written, "writing is a fixed point");
    }
    if let Ok(image) = hex::decode_region(text) {
        let (start, end) = hex::region();
        let memory = Memory::parse(text).expect("a policy HEX is a HEX");
        assert!(!image.is_empty());
        assert_eq!(memory.bytes.len(), image.len(), "nothing besides the image");
        assert!(memory.bytes.keys().all(|&a| a >= start && a < end));
        assert_eq!(memory.run_from(start, image.len()), image);
        let canonical = hex::image_hex(&image).expect("it fits the region");
        assert_eq!(hex::decode_region(&canonical).unwrap(), image);
        assert_eq!(Memory::parse(&canonical).unwrap(), memory);
    }
});
