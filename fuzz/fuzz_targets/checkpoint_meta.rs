//! Any bytes as a checkpoint file's header and metadata, read as `eval --checkpoint`,
//! `export` and `--resume` read it (`host_trainer::train::checkpoint::read`): never panics,
//! every refusal is the trainer's bad-input error (exit 2) naming the file, and a state that
//! reads has the right format tag and writes back to JSON that reads to the same state.
#![no_main]

use host_trainer::train::checkpoint::{self, TrainState, FORMAT};
use host_trainer::BadInput;
use libfuzzer_sys::fuzz_target;
use std::path::PathBuf;
use std::sync::OnceLock;

/// One file per fuzzing process, rewritten for every input (the reader takes a path).
fn scratch() -> &'static PathBuf {
    static PATH: OnceLock<PathBuf> = OnceLock::new();
    PATH.get_or_init(|| {
        std::env::temp_dir().join(format!(
            "fuzz-checkpoint-{}.safetensors",
            std::process::id()
        ))
    })
}

fuzz_target!(|data: &[u8]| {
    let path = scratch();
    std::fs::write(path, data).expect("the scratch file writes");
    match checkpoint::read(path) {
        Ok((state, bytes)) => {
            assert_eq!(bytes, data);
            assert_eq!(state.format, FORMAT);
            let json = serde_json::to_string(&state).unwrap();
            let again: TrainState = serde_json::from_str(&json).expect("written state reads");
            assert_eq!(serde_json::to_string(&again).unwrap(), json);
        }
        Err(e) => {
            assert!(
                e.downcast_ref::<BadInput>().is_some(),
                "not bad input: {e:#}"
            );
            assert!(e.to_string().contains(&*path.to_string_lossy()), "{e}");
        }
    }
});
