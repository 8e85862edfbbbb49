//! Format stability: images written by earlier versions must still decode to the same thing.
//!
//! Rule: never edit a golden file. A format change that makes one unreadable bumps
//! `FORMAT_VERSION`, adds a new golden file for the new version, and keeps reading the old
//! version (or documents that it was dropped, with the release that dropped it).

use firmware::inference::{forward, Scratch};
use policy_format::{PolicyImage, PolicyView, TaskKind};
use tests::{fixtures_dir, golden_graph_image};

fn golden_bytes() -> Vec<u8> {
    let path = fixtures_dir().join("graph-v1.kpol");
    if std::env::var_os("BLESS_GOLDEN").is_some() {
        let bytes = golden_graph_image().to_bytes().unwrap();
        std::fs::write(&path, &bytes).unwrap();
    }
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn golden_v1_image_still_decodes() {
    let bytes = golden_bytes();
    let view = PolicyView::parse(bytes.as_slice()).expect("golden image decodes");
    let meta = view.meta();
    assert_eq!(meta.task, TaskKind::Graph);
    assert_eq!(meta.obs.bins, 21);
    assert_eq!(meta.obs.history, 10);
    assert_eq!(meta.obs.input_len(), 230);
    let shapes: Vec<(u16, u16)> = view
        .layers()
        .map(|l| (l.desc.inputs, l.desc.outputs))
        .collect();
    assert_eq!(shapes, vec![(230, 8), (8, 4), (4, 2)]);
}

#[test]
fn this_version_rewrites_the_golden_image_byte_for_byte() {
    let bytes = golden_bytes();
    let view = PolicyView::parse(bytes.as_slice()).unwrap();
    assert_eq!(PolicyImage::from_view(&view).to_bytes().unwrap(), bytes);
}

#[test]
fn golden_v1_image_gives_the_same_actions() {
    let bytes = golden_bytes();
    let view = PolicyView::parse(bytes.as_slice()).unwrap();
    let mut scratch = Scratch::<16>::default();
    let input: Vec<i8> = (0..230).map(|j| ((j * 5) % 100) as i8).collect();
    let a = forward(&view, (&input, &[]), &mut scratch);
    let b = forward(&view, (&input[..100], &input[100..]), &mut scratch);
    assert_eq!(a, b);
    // Recorded when the golden file was made; a change here means inference changed.
    let expected = std::fs::read_to_string(fixtures_dir().join("graph-v1.action"))
        .map(|s| s.trim().to_string())
        .unwrap_or_default();
    let got = format!("{} {}", a.r, a.phi);
    if std::env::var_os("BLESS_GOLDEN").is_some() {
        std::fs::write(fixtures_dir().join("graph-v1.action"), &got).unwrap();
    } else {
        assert_eq!(got, expected);
    }
}
