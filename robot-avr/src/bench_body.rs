// The body of the simavr benchmark, shared by the `bench` (dense built-in image) and
// `bench_streaming` (streaming built-in image) binaries: each defines `IMAGE` and includes
// this file. Not a module of the library.

use core::ptr::{addr_of, addr_of_mut};
use firmware::message::{KiloMessage, Payload};
use firmware::{ControllerConfig, Hal, Led, Status, WeightStore};
use policy_format::ImageStore;
use robot_avr::progmem::Progmem;
use robot_avr::{cycles, reg, stack, uart, KiloController};

robot_avr::cycle_counter_vector!();

/// Control steps measured per pass.
const STEPS: u32 = 8;
/// Simulated neighbours (mm, centre to centre), shifted a little every step.
const DISTANCES_MM: [u16; 6] = [36, 44, 51, 58, 64, 69];

/// The robot's store with optional timing of every dot product (off for `step_cycles`, so
/// that figure includes only a flag test per row).
struct Timed(Progmem);

static mut TIMING: bool = false;
static mut DOT_CYCLES: u32 = 0;
static mut DOT_CALLS: u32 = 0;

impl ImageStore for Timed {
    fn len(&self) -> usize {
        self.0.len()
    }
    fn read(&self, offset: usize, out: &mut [u8]) {
        self.0.copy_to(offset, out)
    }
    fn byte(&self, offset: usize) -> u8 {
        self.0.get(offset)
    }
}

impl WeightStore for Timed {
    const PAIRED_ROWS: bool = Progmem::PAIRED_ROWS;

    fn dot_i8(&self, offset: usize, x: &[i8]) -> i32 {
        self.dot2_i8(offset, x, &[])
    }

    fn dot2_i8(&self, offset: usize, a: &[i8], b: &[i8]) -> i32 {
        // SAFETY: single-threaded; the interrupt never touches these.
        unsafe {
            if !addr_of!(TIMING).read_volatile() {
                return self.0.dot2_i8(offset, a, b);
            }
            let t0 = cycles::now();
            let r = self.0.dot2_i8(offset, a, b);
            let t1 = cycles::now();
            let p = addr_of_mut!(DOT_CYCLES);
            p.write(p.read() + t1.wrapping_sub(t0));
            let c = addr_of_mut!(DOT_CALLS);
            c.write(c.read() + 1);
            r
        }
    }

    fn read_i32(&self, at: usize) -> i32 {
        self.0.read_i32(at)
    }

    fn requantize_i8(&self, acc: i32, multiplier: i32, shift: i8, zp: i8) -> i8 {
        self.0.requantize_i8(acc, multiplier, shift, zp)
    }

    fn channel_i8(&self, dot: i32, bias: usize, multiplier: usize, shift: usize, zp: i8) -> i8 {
        self.0.channel_i8(dot, bias, multiplier, shift, zp)
    }

    fn dot2_i8_two_rows(&self, offset: usize, stride: usize, a: &[i8], b: &[i8]) -> [i32; 2] {
        // SAFETY: as in `dot2_i8`.
        unsafe {
            if !addr_of!(TIMING).read_volatile() {
                return self.0.dot2_i8_two_rows(offset, stride, a, b);
            }
            let t0 = cycles::now();
            let r = self.0.dot2_i8_two_rows(offset, stride, a, b);
            let t1 = cycles::now();
            let p = addr_of_mut!(DOT_CYCLES);
            p.write(p.read() + t1.wrapping_sub(t0));
            let c = addr_of_mut!(DOT_CALLS);
            c.write(c.read() + 1);
            r
        }
    }
}

/// A HAL whose clock the bench sets.
struct BenchHal {
    now: u32,
    rng: u16,
}

impl Hal for BenchHal {
    fn ticks(&mut self) -> u32 {
        self.now
    }
    fn set_motors(&mut self, left: u8, right: u8) {
        core::hint::black_box((left, right));
    }
    fn set_led(&mut self, led: Led) {
        core::hint::black_box(led);
    }
    fn set_outgoing(&mut self, msg: &KiloMessage) {
        core::hint::black_box(msg);
    }
    fn random_u8(&mut self) -> u8 {
        self.rng ^= self.rng << 7;
        self.rng ^= self.rng >> 9;
        self.rng ^= self.rng << 8;
        self.rng as u8
    }
}

static mut CONTROLLER: KiloController<Timed> = KiloController::empty(ControllerConfig::ZERO);

/// Runs `STEPS` control steps; returns the worst and total cycles of the ticks that ran one,
/// and the worst cycles of one received message.
#[inline(never)]
fn run_steps(hal: &mut BenchHal, controller: &mut KiloController<Timed>) -> (u32, u32, u32) {
    let (mut worst, mut total, mut rx) = (0u32, 0u32, 0u32);
    let first = controller.control_steps();
    while controller.control_steps().wrapping_sub(first) < STEPS {
        let shift = (controller.control_steps() % 4) as u16;
        for (i, &d) in DISTANCES_MM.iter().enumerate() {
            let msg = KiloMessage::encode(Payload {
                sender: 100 + i as u16,
                flags: 0,
            });
            let t0 = cycles::now();
            controller.on_raw_message(&msg, d + 2 * shift);
            rx = rx.max(cycles::now().wrapping_sub(t0));
        }
        let before = controller.control_steps();
        let t0 = cycles::now();
        robot_avr::tick(hal, controller);
        let spent = cycles::now().wrapping_sub(t0);
        if controller.control_steps() != before {
            worst = worst.max(spent);
            total += spent;
        }
        hal.now += 1;
    }
    (worst, total, rx)
}

#[no_mangle]
pub extern "C" fn main() -> ! {
    stack::paint();
    uart::init();
    cycles::start();
    reg::enable_interrupts();
    let mut hal = BenchHal {
        now: 0,
        rng: 0xACE1,
    };
    // SAFETY: the only reference to CONTROLLER.
    let slot = unsafe { &mut *addr_of_mut!(CONTROLLER) };
    let t0 = cycles::now();
    robot_avr::boot(
        slot,
        &mut hal,
        Timed(IMAGE.store()),
        ControllerConfig::DEFAULT,
    );
    let controller = slot;
    let boot_cycles = cycles::now().wrapping_sub(t0);
    let boot_peak = stack::peak();
    if let Status::Fault(fault) = controller.status() {
        uart::str("error=policy_refused ");
        uart::field("fault_code", fault.code() as u32);
        uart::newline();
        reg::halt();
    }
    let macs = controller.policy().map_or(0, |v| v.macs()) as u32;
    let (worst, total, rx) = run_steps(&mut hal, controller);
    let peak = stack::peak();
    // SAFETY: single-threaded, see `Timed`.
    unsafe { addr_of_mut!(TIMING).write_volatile(true) };
    run_steps(&mut hal, controller);
    // SAFETY: as above.
    let (dot_cycles, calls) = unsafe { (addr_of!(DOT_CYCLES).read(), addr_of!(DOT_CALLS).read()) };
    let per_step = dot_cycles / STEPS;
    let timer = cycles::overhead();
    uart::field("step_cycles", worst);
    uart::field("step_cycles_mean", total / STEPS);
    uart::field("macs", macs);
    // Each timed call also counted one `now()`; take that out.
    uart::field("dot_cycles", per_step - timer * (calls / STEPS));
    uart::field("rx_cycles", rx);
    uart::field("boot_cycles", boot_cycles);
    uart::field("stack_peak", peak as u32);
    uart::field("stack_peak_boot", boot_peak as u32);
    uart::field("ram_static", stack::static_bytes() as u32);
    uart::field(
        "history_bytes",
        controller.policy().map_or(0, |v| v.meta().history_bytes()) as u32,
    );
    uart::newline();
    uart::str("done\n");
    reg::halt()
}
