//! Any bytes as a trace file: decoding never panics, and a decoded trace writes back (magic,
//! header, records) to bytes that decode to the same trace, bit for bit.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sim_harness::testkit::trace::{Trace, MAGIC};
use sim_harness::testkit::Record;

fn encode(trace: &Trace) -> Vec<u8> {
    let mut out = MAGIC.to_vec();
    out.extend(postcard::to_stdvec(&trace.header).unwrap());
    for r in &trace.records {
        out.extend(postcard::to_stdvec(r).unwrap());
    }
    out
}

fuzz_target!(|data: &[u8]| {
    let Ok(trace) = Trace::decode(data) else {
        return;
    };
    // Compared as bytes: a NaN in a pose is allowed by the format and unequal to itself.
    let bytes = encode(&trace);
    let again = Trace::decode(&bytes).expect("a written trace decodes");
    assert_eq!(encode(&again), bytes);
    assert!(
        bytes.len() <= data.len(),
        "postcard's shortest form is never longer"
    );
    let episodes = trace.episodes();
    let starts = trace
        .records
        .iter()
        .filter(|r| matches!(r, Record::Episode { .. }))
        .count();
    assert_eq!(episodes.len(), starts);
    assert!(episodes.iter().map(|e| e.len()).sum::<usize>() <= trace.records.len());
    let ticks = trace
        .records
        .iter()
        .filter(|r| matches!(r, Record::Tick { .. }))
        .count();
    assert_eq!(trace.ticks().count(), ticks);
});
