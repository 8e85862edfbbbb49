//! Export end to end on a tiny actor: the files exist and agree with the image; `inspect`'s
//! refusals are one-line input errors.

use super::inspect::{inspect_file, summarize, KILOBOT_CAPACITY};
use super::manifest::sha256_hex;
use super::{export, export_world, header, hex, BiasCorrection, ExportOptions};
use crate::nn::Mlp;
use crate::train::config::{Preset, Task, TrainConfig};
use crate::BadInput;
use policy_format::{PolicyView, KILOBOT_POLICY_ADDR};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use std::path::Path;

fn tiny() -> (TrainConfig, Mlp) {
    let cfg = TrainConfig {
        horizon: 10,
        actor_hidden: vec![8],
        ..TrainConfig::preset(Preset::Firmware, Task::Graph, 3)
    };
    let spec = export_world(&cfg, cfg.agents);
    let ddpg = crate::ddpg::DdpgConfig::from_train(&cfg, spec.state_dim(), spec.input_len());
    let actor = Mlp::new(
        &ddpg.actor_spec(),
        &mut Xoshiro256PlusPlus::seed_from_u64(5),
    );
    (cfg, actor)
}

fn options(dir: &Path) -> ExportOptions {
    ExportOptions {
        hex: true,
        c_header: true,
        calibration_episodes: 2,
        calibration_search: Vec::new(),
        eval_episodes: 3,
        kilobot_episodes: 1,
        seed: 4,
        ..ExportOptions::new(dir.join("out").join("policy.kpol"))
    }
}

fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).expect("valid JSON")
}

#[test]
fn the_calibration_search_keeps_the_best_validated_candidate() {
    let dir = tempfile::tempdir().unwrap();
    let (cfg, actor) = tiny();
    let opts = ExportOptions {
        calibration_search: vec![1, 2, 4],
        validation_episodes: 3,
        kilobot_episodes: 0,
        ..options(dir.path())
    };
    let report = export(&actor, &cfg, &opts).unwrap();
    let f = &report.figures;
    let tried: Vec<(usize, bool)> = f
        .calibration_search
        .iter()
        .map(|t| (t.calibration_episodes, t.bias_correction))
        .collect();
    // Each calibration corrected, then plain.
    assert_eq!(
        tried,
        [
            (1, true),
            (1, false),
            (2, true),
            (2, false),
            (4, true),
            (4, false)
        ]
    );
    // The first of the best (ties keep the earlier candidate).
    let best = f
        .calibration_search
        .iter()
        .fold(None::<&super::outcome::CalibrationTrial>, |b, t| match b {
            Some(b) if b.validation_int8_return >= t.validation_int8_return => Some(b),
            _ => Some(t),
        })
        .unwrap();
    assert_eq!(f.calibration_episodes, best.calibration_episodes);
    assert_eq!(f.bias_correction, best.bias_correction);
    // The image on disk is that candidate's: exporting it alone gives the same bytes.
    let alone = ExportOptions {
        calibration_episodes: best.calibration_episodes,
        bias_correction: if best.bias_correction {
            BiasCorrection::On
        } else {
            BiasCorrection::Off
        },
        out: dir.path().join("alone").join("policy.kpol"),
        kilobot_episodes: 0,
        ..options(dir.path())
    };
    export(&actor, &cfg, &alone).unwrap();
    assert_eq!(
        std::fs::read(dir.path().join("out/policy.kpol")).unwrap(),
        std::fs::read(dir.path().join("alone/policy.kpol")).unwrap()
    );
    // `--bias-correction off` searches plain images only, `on` corrected ones only.
    let only = |correction| ExportOptions {
        calibration_search: vec![1, 2],
        validation_episodes: 3,
        bias_correction: correction,
        kilobot_episodes: 0,
        out: dir.path().join("only").join("policy.kpol"),
        ..options(dir.path())
    };
    for (correction, corrected) in [(BiasCorrection::Off, false), (BiasCorrection::On, true)] {
        let f = export(&actor, &cfg, &only(correction)).unwrap().figures;
        let tried: Vec<bool> = f
            .calibration_search
            .iter()
            .map(|t| t.bias_correction)
            .collect();
        assert_eq!(tried, [corrected, corrected]);
        assert_eq!(f.bias_correction, corrected);
    }
    // A zero candidate is refused.
    let bad = ExportOptions {
        calibration_search: vec![0, 2],
        ..options(dir.path())
    };
    assert!(export(&actor, &cfg, &bad)
        .unwrap_err()
        .downcast_ref::<BadInput>()
        .is_some());
}

#[test]
fn export_writes_an_image_and_files_that_agree_with_it() {
    let dir = tempfile::tempdir().unwrap();
    let (cfg, actor) = tiny();
    let source = dir.path().join("fake.safetensors");
    std::fs::write(&source, b"checkpoint bytes").unwrap();
    let opts = ExportOptions {
        source: Some(source.clone()),
        ..options(dir.path())
    };
    let report = export(&actor, &cfg, &opts).unwrap();
    let out = dir.path().join("out");
    let bytes = std::fs::read(out.join("policy.kpol")).unwrap();
    let view = PolicyView::parse(bytes.as_slice()).unwrap();
    view.check_capacity(&KILOBOT_CAPACITY).unwrap();
    let shapes: Vec<(u16, u16)> = view
        .layers()
        .map(|l| (l.desc.inputs, l.desc.outputs))
        .collect();
    assert_eq!(shapes, [(230, 8), (8, 2)]);
    assert_eq!(report.image, summarize(&bytes).unwrap());

    // The manifest describes this image and its source.
    let m = json(&out.join("policy.manifest.json"));
    assert_eq!(m["manifest"], "kpol-manifest-1");
    assert_eq!(m["image"]["bytes"], bytes.len());
    assert_eq!(m["image"]["macs_per_step"], view.macs());
    assert_eq!(m["image"]["format_version"], 1);
    assert_eq!(m["image"]["layout"], "dense");
    assert_eq!(m["image"]["task"], "graph");
    assert_eq!(m["image"]["observation"]["input_len"], 230);
    assert_eq!(m["image"]["observation"]["bins"], 21);
    assert_eq!(m["image"]["layers"][0]["activation"], "elu");
    assert_eq!(m["image"]["layers"][1]["outputs"], 2);
    let crc = u32::from_le_bytes(bytes[bytes.len() - 4..].try_into().unwrap());
    assert_eq!(m["image"]["crc32"], format!("{crc:#010x}"));
    assert_eq!(m["image"]["kilobot_region"]["address"], "0x4800");
    assert_eq!(m["image"]["kilobot_region"]["fits"], true);
    assert_eq!(m["source"]["sha256"], sha256_hex(b"checkpoint bytes"));
    assert_eq!(m["source"]["path"], source.to_str().unwrap());
    assert_eq!(m["tool"]["name"], "host-trainer");
    assert!(m["created"].as_str().unwrap().ends_with('Z'));
    assert_eq!(m["export"]["paper_world"]["episodes"], 3);
    assert_eq!(m["export"]["kilobot_world"]["episode_steps"], 10);
    // The float checkpoint ran in the firmware's place on the same Kilobot episodes.
    let kilobot = &report.figures.kilobot_world.as_ref().unwrap();
    let (float_kilobot, _) = kilobot.float_return.unwrap();
    assert!(float_kilobot.is_finite());
    assert_eq!(
        kilobot.to_float_kilobot,
        (float_kilobot > 0.0).then(|| kilobot.mean_return / float_kilobot)
    );
    assert_eq!(m["export"]["goals"].as_array().unwrap().len(), 2);

    // The report, as written, is the one returned.
    let written = std::fs::read_to_string(out.join("policy.report.json")).unwrap();
    assert_eq!(written, serde_json::to_string_pretty(&report).unwrap());
    assert_eq!(
        json(&out.join("policy.report.json"))["image"]["bytes"],
        bytes.len()
    );
    let f = &report.figures;
    assert_eq!(f.calibration_histories, 2 * 10 * 3);
    assert!(f.action_error.histories > 0);
    assert!(f.action_error.a_r.max_abs >= f.action_error.a_r.mean_abs);
    assert_eq!(f.paper_world.float.episodes, 3);

    // The HEX holds the image at the policy region; the header holds it as an array.
    let text = std::fs::read_to_string(out.join("policy.hex")).unwrap();
    assert!(text.starts_with(":104800"), "{}", &text[..20]);
    assert_eq!(hex::decode_region(&text).unwrap(), bytes);
    let m = hex::Memory::parse(&text).unwrap();
    assert_eq!(m.bytes.keys().next(), Some(&KILOBOT_POLICY_ADDR));
    let h = std::fs::read_to_string(out.join("policy.h")).unwrap();
    assert_eq!(header::parse_array(&h).unwrap(), bytes);
    assert!(h.contains(&format!("#define KPOL_POLICY_LEN {}", bytes.len())));
    assert!(report.table().contains("goal"));
}

#[test]
fn an_overlapping_firmware_is_refused_before_anything_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let (cfg, actor) = tiny();
    let mut fw = hex::Memory::default();
    fw.insert(KILOBOT_POLICY_ADDR - 2, &[1, 2, 3, 4]);
    let fw_path = dir.path().join("fw.hex");
    std::fs::write(&fw_path, fw.to_hex()).unwrap();
    let opts = ExportOptions {
        firmware_hex: Some(fw_path),
        ..options(dir.path())
    };
    let e = export(&actor, &cfg, &opts).unwrap_err();
    assert!(e.downcast_ref::<BadInput>().is_some(), "{e}");
    assert!(e.to_string().contains("policy region"), "{e}");
    assert!(!dir.path().join("out").exists());

    // Below the region it merges.
    let mut fw = hex::Memory::default();
    fw.insert(0, &[9; 40]);
    std::fs::write(dir.path().join("fw.hex"), fw.to_hex()).unwrap();
    let report = export(&actor, &cfg, &opts).unwrap();
    let merged = report.files.combined_hex.unwrap();
    let m = hex::Memory::parse(&std::fs::read_to_string(merged).unwrap()).unwrap();
    assert_eq!(m.run_from(0, 100), [9; 40]);
    let image = std::fs::read(&report.files.policy).unwrap();
    assert_eq!(m.run_from(KILOBOT_POLICY_ADDR, usize::MAX), image);
}

#[test]
fn inspect_refuses_bad_files_with_one_line_input_errors() {
    let dir = tempfile::tempdir().unwrap();
    let image =
        sim_harness::kilobot::random_policy_image(policy_format::TaskKind::Graph, &[8], 1).unwrap();
    let write = |name: &str, bytes: &[u8]| {
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    };
    let good = write("good.kpol", &image);
    assert_eq!(inspect_file(&good).unwrap().bytes, image.len());
    let as_hex = write("good.hex", hex::image_hex(&image).unwrap().as_bytes());
    assert_eq!(inspect_file(&as_hex).unwrap(), inspect_file(&good).unwrap());

    let mut crc = image.clone();
    crc[40] ^= 0x10;
    let mut magic = image.clone();
    magic[0] = b'X';
    let cases = [
        (write("crc.kpol", &crc), "CRC mismatch"),
        (write("short.kpol", &image[..image.len() / 2]), "truncated"),
        (write("magic.kpol", &magic), "bad magic"),
        (write("empty.kpol", &[]), "truncated"),
        (dir.path().join("missing.kpol"), "missing.kpol"),
        (write("bad.hex", b":10480000zz\n"), "bad HEX record"),
    ];
    for (path, needle) in cases {
        let e = inspect_file(&path).unwrap_err();
        let msg = e.to_string();
        assert!(e.downcast_ref::<BadInput>().is_some(), "{msg}");
        assert!(msg.starts_with(&path.display().to_string()), "{msg}");
        assert!(msg.contains(needle), "{needle}: {msg}");
        assert!(!msg.contains('\n'), "{msg}");
    }
}

#[test]
fn an_image_the_robot_cannot_hold_is_flagged() {
    let wide =
        sim_harness::kilobot::random_policy_image(policy_format::TaskKind::Graph, &[8, 40], 1)
            .unwrap();
    let s = summarize(&wide).unwrap();
    assert!(s.kilobot_region.fits);
    assert!(!s.robot_firmware.fits);
    assert!(s.robot_firmware.refused.unwrap().contains("width"));
}
