//! The crate's layering, checked on its source: the command line (`src/cli/`, `src/main.rs`)
//! sits on a library that never reaches back into it, and no source file grows past what one
//! reader can hold.

use std::path::{Path, PathBuf};

/// Longest source file allowed, in lines.
const MAX_LINES: usize = 550;

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("directory entry").path())
        .collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

fn crate_src(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("workspace root")
        .join(name)
        .join("src")
}

#[test]
fn only_the_command_line_knows_clap_and_the_cli_module() {
    let src = crate_src("host-trainer");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let offenders: Vec<String> = files
        .iter()
        .filter(|f| {
            let rel = f.strip_prefix(&src).expect("under src");
            !(rel.starts_with("cli") || rel == Path::new("main.rs"))
        })
        .filter_map(|f| {
            let text = std::fs::read_to_string(f).expect("readable source");
            let hits: Vec<String> = text
                .lines()
                .enumerate()
                .filter(|(_, l)| l.contains("clap") || l.contains("crate::cli"))
                .map(|(i, l)| format!("{}:{}: {}", f.display(), i + 1, l.trim()))
                .collect();
            (!hits.is_empty()).then(|| hits.join("\n"))
        })
        .collect();
    assert!(
        offenders.is_empty(),
        "library modules that mention `clap` or `crate::cli` (argument parsing belongs in \
         src/cli/):\n{}",
        offenders.join("\n")
    );
}

#[test]
fn no_source_file_is_longer_than_the_limit() {
    let mut files = Vec::new();
    for name in ["host-trainer", "sim-harness"] {
        rust_files(&crate_src(name), &mut files);
    }
    assert!(files.len() > 20, "found only {} source files", files.len());
    let offenders: Vec<String> = files
        .iter()
        .filter_map(|f| {
            let lines = std::fs::read_to_string(f)
                .expect("readable source")
                .lines()
                .count();
            (lines > MAX_LINES).then(|| format!("{lines:>5}  {}", f.display()))
        })
        .collect();
    assert!(
        offenders.is_empty(),
        "source files over {MAX_LINES} lines (split them into focused modules):\n{}",
        offenders.join("\n")
    );
}
