//! The IR receive path with any bytes: a mailbox configuration (every pattern is one), then
//! 12-byte kilolib messages with a distance, fed to a robot running a shipped image. Never
//! panics; a message is accepted exactly when its CRC and type are right and it is not the
//! robot's own echo; what decodes encodes back to a message that decodes the same.
#![no_main]

use firmware::mailbox::{decode_config, encode_config, CONFIG_LEN};
use firmware::message::{KiloMessage, Payload, FLAG_TARGET_BEACON, MESSAGE_LEN};
use firmware::Controller;
use libfuzzer_sys::fuzz_target;

static IMAGE: &[u8] = include_bytes!("../../policies/graph-3.kpol");
const NEIGHBOURS: usize = 8;

fuzz_target!(|data: &[u8]| {
    let Some((config_bytes, mut rest)) = data.split_first_chunk::<CONFIG_LEN>() else {
        return;
    };
    let config = decode_config(config_bytes);
    assert_eq!(&encode_config(&config), config_bytes);
    let mut robot: Controller<&[u8], NEIGHBOURS, 320, 64> = Controller::new(IMAGE, config);
    let mut now = 0u32;
    while let Some((slot, next)) = rest.split_first_chunk::<{ MESSAGE_LEN + 3 }>() {
        rest = next;
        let msg = KiloMessage(slot[..MESSAGE_LEN].try_into().unwrap());
        let distance = u16::from_le_bytes([slot[MESSAGE_LEN], slot[MESSAGE_LEN + 1]]);
        let decoded = msg.decode();
        if let Some(Payload { sender, flags }) = decoded {
            assert_eq!(sender, u16::from_le_bytes([msg.0[0], msg.0[1]]));
            assert_eq!(flags, msg.0[2]);
            assert_eq!(
                KiloMessage::encode(Payload { sender, flags }).decode(),
                decoded
            );
        }
        let own_echo = decoded
            .is_some_and(|p| p.sender == config.robot_id && p.flags & FLAG_TARGET_BEACON == 0);
        let accepted = robot.on_raw_message(&msg, distance);
        assert_eq!(accepted, decoded.is_some() && !own_echo);
        assert!(robot.neighbours().len() <= NEIGHBOURS);
        // The last byte moves the clock on and runs a control pass.
        now = now.wrapping_add(slot[MESSAGE_LEN + 2] as u32);
        let _ = robot.step(now);
    }
    assert!(
        robot.outgoing().decode().is_some(),
        "the robot's own message is valid"
    );
});
