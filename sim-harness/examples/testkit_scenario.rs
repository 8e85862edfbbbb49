//! A firmware-in-the-loop scenario with `sim_harness::testkit`, as a user's test would write
//! it: `cargo run -p sim-harness --example testkit_scenario -- [POLICY_FILE]` runs six robots
//! (a seeded random graph image unless a file is given) in a 200 mm box for 100 control
//! steps, prints the per-step table and the message counters, writes a trace, and checks a
//! few properties the way `assert_*` would in a `#[test]` (printing the failure instead of
//! panicking).

use sim_harness::kilobot::ChannelEventKind;
use sim_harness::testkit::{Scenario, Trace};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let trace = std::env::temp_dir().join("testkit_scenario.kbt");
    let scenario = match std::env::args().nth(1) {
        Some(path) => Scenario::graph().policy(std::fs::read(path)?),
        None => Scenario::graph().random_policy(&[32, 16], 1),
    };
    let report = scenario
        .in_box(200.0)
        .robots(6)
        .seed(42)
        .trace_file(&trace)
        .run_steps(100)?;
    println!("{}", report.summary);
    print!("{}", report.table(Some(50)));
    let m = report.messages();
    println!(
        "messages: {} sent, {} delivered, {} lost, {} corrupted; {} collisions; return {:.3}",
        m.sent, m.delivered, m.lost, m.corrupted, report.episode.collisions, report.episode.ret
    );
    let checks = [
        report.check_all_running(),
        report.check_delivered_at_least(100),
        report.check_lost_fraction_at_most(0.2),
        report.check_edges_at_least(50, 1),
    ];
    for failure in checks.iter().filter_map(|c| c.as_ref().err()) {
        println!("\n{}", failure.assertion);
        println!("  measured: {}", failure.measured);
    }
    let decoded = Trace::read(&trace)?;
    println!(
        "\ntrace: {} ({} ticks, {} sends recorded)",
        trace.display(),
        decoded.ticks().count(),
        decoded.count_messages(ChannelEventKind::Sent)
    );
    Ok(())
}
