//! The firmware-in-the-loop build: the robot's controller (same `firmware::Controller`, same
//! capacity, same policy region, same int8 kernel) driven through the mailbox of
//! `firmware::mailbox` instead of the Kilobot's timers, motors and IR. A harness running this
//! ELF in libsimavr feeds it the messages and clock of a simulated world and reads back its
//! motor duties, LED and outgoing message (sim-harness, feature `avr`).
#![no_std]
#![no_main]

use core::ptr::{addr_of, addr_of_mut};
use firmware::mailbox as mb;
use firmware::message::{KiloMessage, MESSAGE_LEN};
use firmware::{ControllerConfig, Status};
use robot_avr::progmem::Progmem;
use robot_avr::KiloController;

/// The mailbox. `#[no_mangle]` so the harness finds it by name in the ELF's symbol table.
#[no_mangle]
static mut FITL_MAILBOX: [u8; mb::MAILBOX_LEN] = [0; mb::MAILBOX_LEN];

static mut CONTROLLER: KiloController = KiloController::empty(ControllerConfig::ZERO);

fn read(i: usize) -> u8 {
    // SAFETY: in bounds (callers use the layout's offsets); volatile because the harness
    // writes the mailbox between instructions.
    unsafe { addr_of!(FITL_MAILBOX).cast::<u8>().add(i).read_volatile() }
}

fn write(i: usize, v: u8) {
    // SAFETY: as in `read`.
    unsafe {
        addr_of_mut!(FITL_MAILBOX)
            .cast::<u8>()
            .add(i)
            .write_volatile(v)
    }
}

fn read_array<const N: usize>(at: usize) -> [u8; N] {
    let mut b = [0u8; N];
    for (k, v) in b.iter_mut().enumerate() {
        *v = read(at + k);
    }
    b
}

fn publish(controller: &KiloController) {
    for (k, &b) in controller.outgoing().0.iter().enumerate() {
        write(mb::OUTGOING_AT + k, b);
    }
}

#[no_mangle]
pub extern "C" fn main() -> ! {
    write(mb::MAGIC_AT, mb::MAGIC as u8);
    write(mb::MAGIC_AT + 1, (mb::MAGIC >> 8) as u8);
    while read(mb::STATE_AT) != mb::STATE_CONFIGURED {}
    let config = mb::decode_config(&read_array::<{ mb::CONFIG_LEN }>(mb::CONFIG_AT));
    // SAFETY: the only reference to CONTROLLER.
    let controller = unsafe { &mut *addr_of_mut!(CONTROLLER) };
    controller.configure(config);
    controller.load(Progmem::policy_region());
    let status = match controller.status() {
        Status::Running => 0,
        Status::Fault(f) => f.code(),
    };
    write(mb::STATUS_AT, status);
    publish(controller);
    write(mb::STATE_AT, mb::STATE_BOOTED);
    loop {
        let request = read(mb::REQUEST_AT);
        if request == read(mb::DONE_AT) {
            continue;
        }
        let count = (read(mb::RX_COUNT_AT) as usize).min(mb::RX_SLOTS);
        let mut accepted = 0u8;
        for i in 0..count {
            let at = mb::RX_AT + i * mb::RX_SLOT_LEN;
            let msg = KiloMessage(read_array::<MESSAGE_LEN>(at));
            let d = u16::from_le_bytes(read_array::<2>(at + MESSAGE_LEN));
            if controller.on_raw_message(&msg, d) {
                accepted |= 1 << i;
            }
        }
        write(mb::ACCEPTED_AT, accepted);
        if read(mb::COMMAND_AT) & mb::COMMAND_TICK != 0 {
            let now = u32::from_le_bytes(read_array::<4>(mb::NOW_AT));
            let cmd = controller.step(now);
            write(mb::OUTPUT_AT, cmd.left);
            write(mb::OUTPUT_AT + 1, cmd.right);
            write(mb::OUTPUT_AT + 2, cmd.led.packed());
            if controller.take_outgoing_changed() {
                publish(controller);
            }
        }
        write(mb::DONE_AT, request);
    }
}
