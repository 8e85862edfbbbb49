//! The host library's `kp_robot_calibrate_*` calls: two robots calibrating side by side in
//! their own `kp_calibrator_t`, each beside its own reference and at its own turn rate, each
//! measures its own rate (no state shared), and NULLs are answered safely.

use firmware::message::{KiloMessage, Payload};
use kilopolicy_host::{
    kp_robot_calibrate_init, kp_robot_calibrate_message_rx, kp_robot_calibrate_message_tx,
    kp_robot_calibrate_rate, kp_robot_calibrate_step, Calibrator, KpConfig, KpOutput,
    KP_CALIBRATOR_SIZE,
};
use std::mem::MaybeUninit;

#[repr(C, align(8))]
struct KpCalibratorT([u8; KP_CALIBRATOR_SIZE]);

fn config(id: u16) -> KpConfig {
    KpConfig {
        robot_id: id,
        seed: 0,
        turn_left: 0,
        turn_right: 0,
        straight_left: 0,
        straight_right: 0,
    }
}

#[test]
fn two_robots_measure_their_own_rates() {
    let mut cals = [
        MaybeUninit::<KpCalibratorT>::uninit(),
        MaybeUninit::uninit(),
    ];
    let ptr = |c: &mut MaybeUninit<KpCalibratorT>| c.as_mut_ptr() as *mut Calibrator;
    let rates = [20.0f64, 40.0];
    let mut angle = [0.0f64; 2];
    let reference = KiloMessage::encode(Payload {
        sender: 99,
        flags: 0,
    });
    for (i, c) in cals.iter_mut().enumerate() {
        unsafe { kp_robot_calibrate_init(ptr(c), &config(i as u16 + 1)) };
    }
    let mut status = [0u8; 2];
    for now in 0..20_000u32 {
        for (i, c) in cals.iter_mut().enumerate() {
            if now % 16 == 5 {
                let a = angle[i].to_radians();
                let d = ((60.0 - 15.0 * a.cos()).powi(2) + (15.0 * a.sin()).powi(2)).sqrt();
                unsafe { kp_robot_calibrate_message_rx(ptr(c), &reference.0, d as u16, now) };
            }
            let mut out = KpOutput {
                left: 0,
                right: 0,
                color: 0,
                message_changed: 0,
            };
            status[i] = unsafe { kp_robot_calibrate_step(ptr(c), now, &mut out) };
            match (
                out.left > 0 && out.left < 255,
                out.right > 0 && out.right < 255,
            ) {
                (true, false) => angle[i] += rates[i] / 31.0,
                (false, true) => angle[i] -= rates[i] / 31.0,
                _ => {}
            }
        }
    }
    assert_eq!(status, [1, 1]);
    let got: Vec<u8> = cals
        .iter_mut()
        .map(|c| unsafe { kp_robot_calibrate_rate(ptr(c)) })
        .collect();
    assert_eq!(got, [20, 40]);
    let mut msg = [0u8; 12];
    assert_eq!(
        unsafe { kp_robot_calibrate_message_tx(ptr(&mut cals[1]), &mut msg) },
        1
    );
    assert_eq!(KiloMessage(msg).decode().map(|p| p.sender), Some(2));
}

#[test]
fn null_calibrators_and_pointers_are_answered_safely() {
    let null = std::ptr::null_mut::<Calibrator>();
    unsafe {
        kp_robot_calibrate_init(null, std::ptr::null());
        kp_robot_calibrate_message_rx(null, std::ptr::null(), 50, 0);
        assert_eq!(kp_robot_calibrate_step(null, 0, std::ptr::null_mut()), 0xFF);
        assert_eq!(kp_robot_calibrate_rate(null), 0xFF);
        assert_eq!(kp_robot_calibrate_message_tx(null, std::ptr::null_mut()), 0);
    }
    let mut cal = MaybeUninit::<KpCalibratorT>::uninit();
    let c = cal.as_mut_ptr() as *mut Calibrator;
    unsafe {
        kp_robot_calibrate_init(c, std::ptr::null());
        kp_robot_calibrate_message_rx(c, std::ptr::null(), 50, 0);
        assert_eq!(kp_robot_calibrate_step(c, 0, std::ptr::null_mut()), 0);
        assert_eq!(kp_robot_calibrate_rate(c), 0xFF);
        assert_eq!(kp_robot_calibrate_message_tx(c, std::ptr::null_mut()), 0);
    }
}
