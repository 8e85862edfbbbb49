//! Round trips, corruption and capacity checks of the image format.

use policy_format::quant::{quantize, random_mlp, Calibration, FloatMlp};
use policy_format::{
    ActionSpec, Capacity, FormatError, Limit, ObservationSpec, PolicyImage, PolicyView, TaskKind,
    FORMAT_VERSION,
};
use proptest::prelude::*;

fn small_obs(task: TaskKind, bins: u8, history: u8) -> ObservationSpec {
    let mut obs = ObservationSpec::paper(task);
    obs.bins = bins;
    obs.history = history;
    obs
}

fn frames(obs: &ObservationSpec, n: usize, seed: u64) -> Vec<Vec<f32>> {
    let action = ActionSpec::PAPER;
    let mut s = seed | 1;
    (0..n)
        .map(|_| {
            (0..obs.input_len())
                .map(|j| {
                    s ^= s << 13;
                    s ^= s >> 7;
                    s ^= s << 17;
                    let q = (s % 128) as f32;
                    q * obs.feature_scale(j, &action)
                })
                .collect()
        })
        .collect()
}

fn image_for(task: TaskKind, obs: ObservationSpec, hidden: &[usize], seed: u64) -> PolicyImage {
    let mlp: FloatMlp = random_mlp(&obs, hidden, seed);
    let inputs = frames(&obs, 16, seed);
    let calib = Calibration::record(&mlp, inputs.iter().map(|v| v.as_slice()));
    quantize(&mlp, task, obs, ActionSpec::PAPER, &calib).expect("quantize")
}

fn small_image() -> Vec<u8> {
    let obs = small_obs(TaskKind::Graph, 5, 2);
    image_for(TaskKind::Graph, obs, &[6], 7).to_bytes().unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    #[test]
    fn round_trips_through_bytes(
        bins in 1u8..24,
        history in 1u8..6,
        hidden in prop::collection::vec(1usize..24, 0..4),
        localization in any::<bool>(),
        seed in any::<u64>(),
    ) {
        let task = if localization { TaskKind::Localization } else { TaskKind::Graph };
        let obs = small_obs(task, bins, history);
        let image = image_for(task, obs, &hidden, seed);
        let bytes = image.to_bytes().unwrap();
        let view = PolicyView::parse(bytes.as_slice()).unwrap();
        prop_assert_eq!(view.meta(), &image.meta);
        prop_assert_eq!(PolicyImage::from_view(&view), image);
        prop_assert_eq!(view.layer_count(), hidden.len() + 1);
    }

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..512)) {
        let _ = PolicyView::parse(bytes.as_slice());
    }

    #[test]
    fn valid_header_with_random_body_never_panics(
        body in prop::collection::vec(any::<u8>(), 0..300),
    ) {
        // A right header and CRC over garbage reaches the metadata decoder and shape checks.
        let mut bytes = b"KPOL".to_vec();
        bytes.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        let meta_len = body.len().min(120);
        bytes.extend_from_slice(&(meta_len as u16).to_le_bytes());
        bytes.extend_from_slice(&((body.len() - meta_len) as u32).to_le_bytes());
        bytes.extend_from_slice(&body);
        let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(&bytes);
        bytes.extend_from_slice(&crc.to_le_bytes());
        let _ = PolicyView::parse(bytes.as_slice());
    }
}

#[test]
fn every_truncation_is_an_error() {
    let bytes = small_image();
    for len in 0..bytes.len() {
        let err = PolicyView::parse(&bytes[..len]).unwrap_err();
        assert!(
            matches!(err, FormatError::Truncated { .. } | FormatError::BadMagic),
            "length {len}: {err:?}"
        );
    }
    let mut longer = bytes.clone();
    longer.push(0);
    assert!(matches!(
        PolicyView::parse(longer.as_slice()),
        Err(FormatError::TrailingBytes { .. })
    ));
}

#[test]
fn every_single_bit_flip_is_an_error() {
    let bytes = small_image();
    for bit in 0..bytes.len() * 8 {
        let mut bad = bytes.clone();
        bad[bit / 8] ^= 1 << (bit % 8);
        assert!(
            PolicyView::parse(bad.as_slice()).is_err(),
            "bit {bit} (byte {}) flip was accepted",
            bit / 8
        );
    }
}

#[test]
fn errors_name_what_is_wrong() {
    let mut bytes = small_image();
    bytes[4] = 9; // version
    let err = PolicyView::parse(bytes.as_slice()).unwrap_err();
    assert_eq!(
        err,
        FormatError::UnsupportedVersion {
            found: 9,
            supported: FORMAT_VERSION
        }
    );
    assert!(err.to_string().contains("version 9"));
    let mut bytes = small_image();
    bytes[0] = b'X';
    assert_eq!(
        PolicyView::parse(bytes.as_slice()).unwrap_err(),
        FormatError::BadMagic
    );
    let mut bytes = small_image();
    let last = bytes.len() - 5;
    bytes[last] ^= 0xFF; // a blob byte: CRC catches it
    assert!(matches!(
        PolicyView::parse(bytes.as_slice()),
        Err(FormatError::CrcMismatch { .. })
    ));
}

#[test]
fn writer_refuses_inconsistent_layers() {
    let obs = small_obs(TaskKind::Graph, 5, 2);
    let mut image = image_for(TaskKind::Graph, obs, &[6], 3);
    image.layers[1].desc.inputs = 7;
    assert!(matches!(
        image.to_bytes(),
        Err(FormatError::ShapeMismatch { layer: 1, .. })
    ));
    let mut image = image_for(TaskKind::Graph, obs, &[6], 3);
    image.layers[0].weights.pop();
    assert!(matches!(
        image.to_bytes(),
        Err(FormatError::ShapeMismatch { layer: 0, .. })
    ));
}

#[test]
fn capacity_is_checked() {
    let obs = ObservationSpec::paper(TaskKind::Graph);
    let bytes = image_for(TaskKind::Graph, obs, &[48, 32], 1)
        .to_bytes()
        .unwrap();
    let view = PolicyView::parse(bytes.as_slice()).unwrap();
    let roomy = Capacity {
        layers: 6,
        input: 260,
        width: 64,
        frame: 26,
    };
    assert_eq!(view.check_capacity(&roomy), Ok(()));
    assert_eq!(view.macs(), 230 * 48 + 48 * 32 + 32 * 2);
    let narrow = Capacity { width: 40, ..roomy };
    assert_eq!(
        view.check_capacity(&narrow),
        Err(FormatError::CapacityExceeded {
            what: Limit::LayerWidth,
            needed: 48,
            capacity: 40
        })
    );
    let short = Capacity {
        input: 200,
        ..roomy
    };
    assert!(matches!(
        view.check_capacity(&short),
        Err(FormatError::CapacityExceeded {
            what: Limit::NetworkInput,
            ..
        })
    ));
}

#[test]
fn weights_are_read_in_place() {
    let bytes = small_image();
    let view = PolicyView::parse(bytes.as_slice()).unwrap();
    let layer = view.layer(0).unwrap();
    let w = view.weights(&layer);
    let start = w.as_ptr() as usize - bytes.as_ptr() as usize;
    assert_eq!(start, layer.weights);
    assert_eq!(w.len(), 6 * view.meta().obs.input_len());
}

fn arb_meta() -> impl Strategy<Value = policy_format::ImageMeta> {
    use policy_format::{Activation, ImageMeta, LayerDesc};
    let layer = (
        any::<u16>(),
        any::<u16>(),
        any::<bool>(),
        any::<i8>(),
        any::<i8>(),
        any::<i8>(),
    )
        .prop_map(|(inputs, outputs, elu, in_zp, acc_zp, out_zp)| LayerDesc {
            inputs,
            outputs,
            activation: if elu {
                Activation::Elu
            } else {
                Activation::Linear
            },
            in_zp,
            acc_zp,
            out_zp,
        });
    (
        any::<bool>(),
        any::<[u8; 4]>(),
        any::<[u16; 5]>(),
        prop::collection::vec(layer, 0..=6),
    )
        .prop_map(|(loc, b, w, layers)| ImageMeta {
            task: if loc {
                TaskKind::Localization
            } else {
                TaskKind::Graph
            },
            obs: ObservationSpec {
                bins: b[0],
                history: b[1],
                task_features: b[2],
                action_features: b[3],
                comm_radius_q8: w[0],
                sigma_q8: w[1],
                comm_radius_mm: w[2],
            },
            action: ActionSpec {
                r_max_q8: w[3],
                phi_max_mrad: w[4],
            },
            layers: layers.into_iter().collect(),
            // Not in the postcard struct (version 2 writes it after it).
            layout: policy_format::ActorLayout::Dense,
        })
}

proptest! {
    /// The robot's hand-written metadata reader decodes exactly what postcard writes.
    #[test]
    fn wire_reader_decodes_what_postcard_writes(meta in arb_meta()) {
        let bytes = postcard::to_stdvec(&meta).unwrap();
        let got = policy_format::decode_meta_for_tests(&bytes);
        prop_assert_eq!(got, Some((meta, bytes.len())));
    }

    /// On arbitrary bytes it never accepts anything postcard would not decode identically.
    #[test]
    fn wire_reader_accepts_only_what_postcard_accepts(bytes in prop::collection::vec(any::<u8>(), 0..64)) {
        if let Some((meta, used)) = policy_format::decode_meta_for_tests(&bytes) {
            let (want, rest) = postcard::take_from_bytes::<policy_format::ImageMeta>(&bytes).unwrap();
            prop_assert_eq!(meta, want);
            prop_assert_eq!(used, bytes.len() - rest.len());
        }
    }
}

/// A streaming actor is a version 2 image with its layout byte; a dense actor is still
/// version 1, so images made before version 2 existed are written byte for byte again.
#[test]
fn streaming_actors_are_version_2_and_dense_ones_stay_version_1() {
    use policy_format::quant::{builtin_image, builtin_streaming_image};
    use policy_format::ActorLayout;
    let dense = builtin_image(TaskKind::Graph, &[32, 16], 1).unwrap();
    assert_eq!(u16::from_le_bytes([dense[4], dense[5]]), 1);
    let view = PolicyView::parse(dense.as_slice()).unwrap();
    assert_eq!(view.meta().layout, ActorLayout::Dense);
    assert_eq!(view.macs(), 230 * 32 + 32 * 16 + 16 * 2);
    assert_eq!(view.meta().history_bytes(), 230);

    let streaming = builtin_streaming_image(TaskKind::Graph, 8, &[32, 16], 1).unwrap();
    assert_eq!(u16::from_le_bytes([streaming[4], streaming[5]]), 2);
    let view = PolicyView::parse(streaming.as_slice()).unwrap();
    let meta = view.meta();
    assert_eq!(meta.layout, ActorLayout::Streaming);
    let shapes: Vec<_> = meta.layers.iter().map(|l| (l.inputs, l.outputs)).collect();
    assert_eq!(shapes, [(23, 8), (80, 32), (32, 16), (16, 2)]);
    assert_eq!(view.macs(), 23 * 8 + 80 * 32 + 32 * 16 + 16 * 2);
    assert_eq!(
        meta.macs_per_history(),
        230 * 8 + 80 * 32 + 32 * 16 + 16 * 2
    );
    assert_eq!(meta.history_bytes(), 80 + 23);
    // Written back from the view, it is the same image.
    assert_eq!(PolicyImage::from_view(&view).to_bytes().unwrap(), streaming);
    // The sizes follow from the shapes alone: 8,951 B dense, 4,681 B streaming (52 %, of
    // which 768 B are the three ELU tables).
    assert_eq!((dense.len(), streaming.len()), (8951, 4681));
    let narrow = builtin_streaming_image(TaskKind::Graph, 7, &[32, 16], 1).unwrap();
    assert_eq!(narrow.len(), 4329);
}
