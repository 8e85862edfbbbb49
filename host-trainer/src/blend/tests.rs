use super::*;
use crate::train::checkpoint::load_checkpoint_state_actor;

fn policy(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../policies")
        .join(format!("{name}.safetensors"))
}

fn tensor(bytes: &[u8], name: &str) -> (Vec<usize>, Vec<f32>) {
    let st = SafeTensors::deserialize(bytes).unwrap();
    let t = st.tensor(name).unwrap();
    let v = t
        .data()
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    (t.shape().to_vec(), v)
}

fn request(from: &str, to: &str, weight: f32, dir: &Path) -> BlendRequest {
    BlendRequest {
        from: policy(from),
        to: policy(to),
        weight,
        out: dir.join("blend.safetensors"),
    }
}

#[test]
fn the_actor_is_interpolated_and_everything_else_is_tos() {
    let dir = tempfile::tempdir().unwrap();
    let req = request("graph-4", "graph-3", 0.25, dir.path());
    let outcome = blend(&req).unwrap();
    let (a, b, c) = (
        std::fs::read(&req.from).unwrap(),
        std::fs::read(&req.to).unwrap(),
        std::fs::read(&req.out).unwrap(),
    );
    for name in ["actor.0.weight", "actor.2.bias", "actor_target.1.weight"] {
        let ((sa, va), (_, vb), (sc, vc)) = (tensor(&a, name), tensor(&b, name), tensor(&c, name));
        assert_eq!(sa, sc, "{name}");
        assert!(
            va != vb,
            "{name}: the two actors differ, or the test shows nothing"
        );
        for ((x, y), z) in va.iter().zip(&vb).zip(&vc) {
            assert_eq!(*z, 0.75 * x + 0.25 * y, "{name}");
        }
    }
    for name in ["critic.0.weight", "critic_target.2.bias", "adam.critic.m"] {
        assert_eq!(tensor(&b, name), tensor(&c, name), "{name} is --to's");
    }
    let (state, _) = load_checkpoint_state_actor(&req.out).unwrap();
    assert_eq!(state, checkpoint::parse_state(&b, &req.to).unwrap());
    assert_eq!(outcome.state, state);
    let record = blend_record(&c).expect("the blend is recorded");
    assert_eq!(record, outcome.record);
    assert_eq!(record.weight, 0.25);
    assert_eq!(record.to_sha256, sha256_hex(&b));
    assert_eq!(record.from_sha256, sha256_hex(&a));
    assert_eq!(blend_record(&b), None, "a trained checkpoint is no blend");
}

#[test]
fn the_end_weights_give_back_each_actor() {
    let dir = tempfile::tempdir().unwrap();
    for (weight, same_as) in [(0.0, "graph-4"), (1.0, "graph-3")] {
        let req = request("graph-4", "graph-3", weight, dir.path());
        blend(&req).unwrap();
        let (want, got) = (
            std::fs::read(policy(same_as)).unwrap(),
            std::fs::read(&req.out).unwrap(),
        );
        for name in ["actor.0.weight", "actor.1.bias", "actor_target.2.weight"] {
            assert_eq!(tensor(&want, name), tensor(&got, name), "{weight}: {name}");
        }
    }
}

#[test]
fn bad_input_names_the_flag_or_file_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (request("graph-4", "graph-3", 1.5, dir.path()), "--weight"),
        (
            request("graph-4", "graph-3", f32::NAN, dir.path()),
            "--weight",
        ),
        // Another observation (26-value frames): the actors' shapes differ.
        (
            request("localization", "graph-3", 0.5, dir.path()),
            "localization.safetensors",
        ),
        (
            BlendRequest {
                from: dir.path().join("missing.safetensors"),
                ..request("graph-4", "graph-3", 0.5, dir.path())
            },
            "missing.safetensors",
        ),
    ];
    for (req, names) in cases {
        let e = blend(&req).unwrap_err();
        assert!(e.downcast_ref::<BadInput>().is_some(), "{e}");
        assert!(e.to_string().contains(names), "{e}");
        assert!(!req.out.exists(), "{e}: nothing written");
    }
}
