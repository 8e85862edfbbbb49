//! External firmware slots: an external robot's outputs drive the world and every difference
//! from its host shadow is reported (the comparison the AVR-in-the-loop test relies on).

use firmware::message::KiloMessage;
use policy_format::TaskKind;
use sim_harness::kilobot::image::random_policy_image;
use sim_harness::kilobot::{ExternalFirmware, ExternalOutput, KilobotConfig, SharedImage, World};

/// Drives both motors at fixed duties and never changes its message.
struct Stubborn {
    outgoing: KiloMessage,
    passes: u32,
}

impl ExternalFirmware for Stubborn {
    fn describe(&self) -> String {
        "stubborn test firmware".into()
    }

    fn boot_outgoing(&self) -> KiloMessage {
        self.outgoing
    }

    fn pass(
        &mut self,
        _now: u32,
        received: &[(KiloMessage, u16)],
    ) -> Result<ExternalOutput, String> {
        self.passes += 1;
        if self.passes > 200 {
            return Err("worn out".into());
        }
        Ok(ExternalOutput {
            left: 90,
            right: 91,
            led: 0b11_0000,
            outgoing: self.outgoing,
            accepted: (1u32 << received.len()) - 1,
        })
    }
}

fn world() -> World {
    let policy = random_policy_image(TaskKind::Graph, &[16], 2).unwrap();
    World::new(
        &SharedImage::new(&policy),
        &KilobotConfig::default(),
        TaskKind::Graph,
        3,
        9,
    )
    .unwrap()
}

#[test]
fn differences_are_reported_and_the_external_drives_the_robot() {
    let mut w = world();
    let outgoing = w.robots()[1].firmware.hal.outgoing;
    w.attach_external(
        1,
        Box::new(Stubborn {
            outgoing,
            passes: 0,
        }),
    )
    .unwrap();
    w.tick();
    assert_eq!(
        (w.robots()[1].command.left, w.robots()[1].command.right),
        (90, 91)
    );
    assert_eq!(w.robots()[1].firmware.hal.led.b, 3);
    for _ in 0..100 {
        w.tick();
    }
    let stats = w.external_stats();
    assert!(stats.mismatch_count > 0);
    let first = &stats.mismatches[0];
    assert_eq!((first.robot, first.field), (1, "motors and led"));
    assert!(first.external.contains("90"), "{first:?}");
    assert_eq!(stats.passes, 101);
}

#[test]
fn an_external_error_is_kept_and_the_shadow_takes_over() {
    let mut w = world();
    let outgoing = w.robots()[0].firmware.hal.outgoing;
    w.attach_external(
        0,
        Box::new(Stubborn {
            outgoing,
            passes: 0,
        }),
    )
    .unwrap();
    for _ in 0..300 {
        w.tick();
    }
    let stats = w.external_stats();
    assert!(stats
        .error
        .as_deref()
        .is_some_and(|e| e.contains("worn out")));
    assert_eq!(stats.passes, 200);
}

#[test]
fn a_firmware_that_booted_differently_is_refused() {
    let mut w = world();
    let wrong = KiloMessage([7; 12]);
    let err = w
        .attach_external(
            2,
            Box::new(Stubborn {
                outgoing: wrong,
                passes: 0,
            }),
        )
        .unwrap_err();
    assert!(err.contains("booted with message"), "{err}");
    assert!(w
        .attach_external(
            9,
            Box::new(Stubborn {
                outgoing: wrong,
                passes: 0
            })
        )
        .is_err());
}
