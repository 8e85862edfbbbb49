//! The image as a C header (`policy.h`): a `PROGMEM` byte array for firmware that compiles
//! the policy in instead of flashing it at the policy region. Off-AVR (`__AVR__` undefined)
//! `PROGMEM` is defined empty, so the header also compiles in host tools and tests.

use crate::summary::ImageSummary;
use std::fmt::Write;

/// Bytes per line of the array.
const PER_LINE: usize = 12;

/// The header text for `image` (described by `summary`).
pub fn c_header(image: &[u8], summary: &ImageSummary) -> String {
    let n = image.len();
    let o = &summary.observation;
    let shapes: Vec<String> = summary
        .layers
        .iter()
        .map(|l| format!("{}->{} {}", l.inputs, l.outputs, l.activation))
        .collect();
    let mut s = String::with_capacity(n * 6 + 1024);
    // Dense images keep the header they always had; a streaming one says what its layers are.
    let layout = if summary.layout == "streaming" {
        "\n * Streaming actor: layer 0 is a frame encoder shared over the history (the robot keeps\n\
         \x20* the older frames' codes); the MACs are one step's."
    } else {
        ""
    };
    let _ = write!(
        s,
        "/* A Kilobot policy image (kpol format version {version}), written by host-trainer {tool}\n\
         \x20* `export`. Task: {task}; observation: K = {bins} bins, history of {hist} frames of {frame}\n\
         \x20* ({inputs} int8 inputs); actions a_r in [0, {r}], a_phi in [-{phi:.4}, {phi:.4}].\n\
         \x20* Layers: {shapes}. {n} bytes, {macs} MACs per control step, CRC-32 {crc}.{layout}\n\
         \x20* Flash policy.hex at the policy region instead, or compile this array into the firmware;\n\
         \x20* read it with pgm_read_byte (it lives in program memory on the AVR). */\n",
        version = summary.format_version,
        tool = env!("CARGO_PKG_VERSION"),
        task = summary.task,
        bins = o.bins,
        hist = o.history,
        frame = o.frame_len,
        inputs = o.input_len,
        r = summary.action.r_max,
        phi = summary.action.phi_max,
        shapes = shapes.join(", "),
        macs = summary.macs_per_step,
        crc = summary.crc32,
    );
    s.push_str(
        "#ifndef KPOL_POLICY_H\n#define KPOL_POLICY_H\n\n#include <stdint.h>\n\
         #if defined(__AVR__)\n#include <avr/pgmspace.h>\n#elif !defined(PROGMEM)\n\
         #define PROGMEM\n#endif\n\n",
    );
    let _ = writeln!(s, "#define KPOL_POLICY_LEN {n}");
    let _ = writeln!(s, "#define KPOL_POLICY_CRC32 {}u", summary.crc32);
    let _ = writeln!(s, "\nstatic const uint8_t kpol_policy[{n}] PROGMEM = {{");
    for line in image.chunks(PER_LINE) {
        let items: Vec<String> = line.iter().map(|b| format!("0x{b:02x}")).collect();
        let _ = writeln!(s, "    {},", items.join(", "));
    }
    s.push_str("};\n\n#endif /* KPOL_POLICY_H */\n");
    s
}

/// The bytes of the `kpol_policy` array in a header (tests, tools).
pub fn parse_array(header: &str) -> Option<Vec<u8>> {
    let start = header.find("kpol_policy[")?;
    let body = &header[start..];
    let open = body.find('{')? + 1;
    let close = body.find('}')?;
    body[open..close]
        .split(',')
        .map(str::trim)
        .filter(|t| !t.is_empty())
        .map(|t| u8::from_str_radix(t.strip_prefix("0x")?, 16).ok())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::summary::summarize;
    use sim_harness::kilobot::random_policy_image;

    #[test]
    fn the_header_holds_exactly_the_image() {
        let image = random_policy_image(policy_format::TaskKind::Graph, &[8], 3).unwrap();
        let summary = summarize(&image).unwrap();
        let h = c_header(&image, &summary);
        let n = image.len();
        assert!(h.contains(&format!(
            "static const uint8_t kpol_policy[{n}] PROGMEM = {{"
        )));
        assert!(h.contains(&format!("#define KPOL_POLICY_LEN {n}\n")));
        assert!(h.contains("#include <avr/pgmspace.h>"));
        assert!(h.contains("#define PROGMEM\n"));
        assert!(h.contains(&summary.crc32));
        assert!(h.contains("230->8 elu, 8->2 linear"));
        // Exactly N byte literals in the array, and they are the image.
        let body = &h[h.find("PROGMEM = {").unwrap()..];
        assert_eq!(body.matches("0x").count(), n);
        assert_eq!(parse_array(&h).unwrap(), image);
    }
}
