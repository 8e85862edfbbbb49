//! The largest real Kilobot swarm, 1,024 robots, with `sim_harness::testkit`:
//! `cargo run --release -p sim-harness --example swarm_1024 -- [POLICY_FILE] [SECONDS]` places
//! them in a hexagonal block (40 mm centre to centre, as labs lay a swarm out) in a 2.5 m
//! box, runs the firmware (policies/graph-6-robot.kpol unless a file is given) for the given
//! simulated seconds (default 60), and prints the step table every 10 steps, the message
//! counters, and how fast it ran.

use sim_harness::testkit::Scenario;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let policy = args.next().unwrap_or_else(|| {
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../policies/graph-6-robot.kpol"
        )
        .into()
    });
    let seconds: f64 = match args.next() {
        Some(s) => s
            .parse()
            .map_err(|_| format!("`{s}` is not a number of seconds"))?,
        None => 60.0,
    };
    let ticks = (seconds * sim_harness::kilobot::TICKS_PER_SECOND).round() as u32;
    let started = Instant::now();
    let report = Scenario::graph()
        .policy(std::fs::read(&policy).map_err(|e| format!("{policy}: {e}"))?)
        .in_box(2500.0)
        .hex_block(1024, 40.0)
        .sample_every(31 * 10)
        .seed(1)
        .run_ticks(ticks)?;
    let wall = started.elapsed().as_secs_f64();
    println!("{}", report.summary);
    print!("{}", report.table(Some(10)));
    let m = report.messages();
    println!(
        "messages: {} sent, {} delivered, {} lost, {} corrupted; {} body contacts",
        m.sent, m.delivered, m.lost, m.corrupted, report.episode.collisions
    );
    match report.check_all_running() {
        Ok(()) => println!("all 1,024 robots running (no firmware fault)"),
        Err(f) => println!("{}\n  measured: {}", f.assertion, f.measured),
    }
    println!(
        "{seconds:.0} simulated s in {wall:.2} s wall ({:.0}x real time, setup included)",
        seconds / wall
    );
    Ok(())
}
