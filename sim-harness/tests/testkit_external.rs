//! External firmware on chosen robots of a scenario: a replica of the host firmware agrees
//! with its shadow on every pass (and the run is the same as without it), a stub that differs
//! is reported with a readable failure, and bad factories or robots fail the run.

use firmware::message::KiloMessage;
use sim_harness::kilobot::{ExternalFirmware, ExternalOutput};
use sim_harness::testkit::{HostReplica, Scenario, ScenarioError};

fn scenario() -> Scenario {
    Scenario::graph()
        .random_policy(&[8], 6)
        .in_box(150.0)
        .robots(4)
        .seed(3)
}

/// The host firmware, but from tick `from` on its left duty is one off.
struct OffByOne {
    inner: HostReplica,
    from: u32,
}

impl ExternalFirmware for OffByOne {
    fn describe(&self) -> String {
        "left duty one off".into()
    }

    fn boot_outgoing(&self) -> KiloMessage {
        self.inner.boot_outgoing()
    }

    fn pass(&mut self, now: u32, rx: &[(KiloMessage, u16)]) -> Result<ExternalOutput, String> {
        let mut out = self.inner.pass(now, rx)?;
        if now >= self.from {
            out.left = out.left.wrapping_add(1);
        }
        Ok(out)
    }
}

#[test]
fn a_host_replica_agrees_on_every_pass_and_changes_nothing() {
    let plain = scenario().run_steps(4).unwrap();
    let report = scenario()
        .external(1, |w, r| Ok(Box::new(HostReplica::for_robot(w, r)?)))
        .external(3, |w, r| Ok(Box::new(HostReplica::for_robot(w, r)?)))
        .run_steps(4)
        .unwrap();
    report.assert_no_external_mismatch().assert_all_running();
    let x = &report.external;
    assert_eq!(x.robots, vec![1, 3]);
    assert_eq!(x.passes, 2 * report.episode.ticks as u64);
    assert!(x.receptions > 0, "the replicas received messages");
    assert_eq!((x.mismatch_count, x.error.as_deref()), (0, None));
    // The external robots drove the world exactly as their host firmware would have.
    assert_eq!(report.rows, plain.rows);
    assert_eq!(report.episode.ret, plain.episode.ret);
    assert!(report
        .summary
        .to_string()
        .contains("external firmware on robots [1, 3]"));
    assert!(plain.external.robots.is_empty());
}

#[test]
fn a_differing_stub_is_reported_with_robot_tick_output_and_step() {
    let report = scenario()
        .external(2, |w, r| {
            Ok(Box::new(OffByOne {
                inner: HostReplica::for_robot(w, r)?,
                from: 60,
            }))
        })
        .run_steps(4)
        .unwrap();
    let x = &report.external;
    assert!(x.mismatch_count > 0);
    let first = &x.mismatches[0];
    assert_eq!((first.robot, first.field), (2, "motors and led"));
    assert!(first.tick >= 60, "{first:?}");
    let failure = report.check_no_external_mismatch().unwrap_err();
    let text = failure.to_string();
    assert!(
        text.contains("check failed: external firmware matches the host firmware"),
        "{text}"
    );
    assert!(
        text.contains(&format!("{} mismatches over", x.mismatch_count)),
        "{text}"
    );
    assert!(
        text.contains(&format!(
            "robot 2 tick {}: motors and led: host",
            first.tick
        )),
        "{text}"
    );
    assert!(text.contains("seed 3"), "{text}");
    // The step the first mismatch happened in is flagged in the table.
    let step = report
        .rows
        .iter()
        .find(|r| r.tick >= first.tick)
        .map(|r| r.step);
    if let Some(step) = step {
        assert!(text.contains(&format!("  >{step:>6}")), "{text}");
    }
    let panic = std::panic::catch_unwind(|| {
        report.assert_no_external_mismatch();
    });
    assert!(panic.is_err());
}

#[test]
fn no_external_robot_is_a_failed_check_not_a_silent_pass() {
    let report = scenario().run_steps(1).unwrap();
    let text = report.check_no_external_mismatch().unwrap_err().to_string();
    assert!(text.contains("no robot ran external firmware"), "{text}");
}

#[test]
fn bad_factories_robots_and_boot_messages_fail_the_run() {
    let err = scenario()
        .external(1, |_, _| Err("no such chip".into()))
        .run_steps(1)
        .unwrap_err();
    assert!(matches!(err, ScenarioError::External { robot: 1, .. }));
    assert_eq!(err.to_string(), "robot 1's external firmware: no such chip");
    let err = scenario()
        .external(7, |w, r| Ok(Box::new(HostReplica::for_robot(w, r)?)))
        .run_steps(1)
        .unwrap_err();
    assert!(
        err.to_string().contains("no robot 7 (the scenario has 4)"),
        "{err}"
    );
    // A replica of another robot boots with that robot's id in its message: refused.
    let err = scenario()
        .external(0, |w, _| Ok(Box::new(HostReplica::for_robot(w, 1)?)))
        .run_steps(1)
        .unwrap_err();
    assert!(err.to_string().contains("booted with message"), "{err}");
    // Giving a robot again replaces its firmware.
    let report = scenario()
        .external(0, |_, _| Err("replaced".into()))
        .external(0, |w, r| Ok(Box::new(HostReplica::for_robot(w, r)?)))
        .run_steps(1)
        .unwrap();
    report.assert_no_external_mismatch();
    assert_eq!(report.external.robots, vec![0]);
}

/// Needs `--features avr` and `cargo xtask avr-build` (target/robot/fitl.{hex,elf}).
#[cfg(feature = "avr")]
#[test]
fn avr_robots_in_a_scenario_match_the_host_firmware() {
    let files = sim_harness::kilobot::avr::AvrFiles::default_build();
    assert!(
        files.hex.exists() && files.elf.exists(),
        "{} missing: run `cargo xtask avr-build` first",
        files.hex.display()
    );
    let policy = sim_harness::kilobot::random_policy_image(
        policy_format::TaskKind::Graph,
        &policy_format::FIRMWARE_ACTOR_HIDDEN,
        11,
    )
    .unwrap();
    let report = Scenario::graph()
        .policy(policy)
        .in_box(150.0)
        .robots(3)
        .seed(5)
        .avr_robots(&[0, 2])
        .run_steps(2)
        .unwrap();
    report.assert_no_external_mismatch();
    assert_eq!(report.external.robots, vec![0, 2]);
    assert!(report.external.passes > 0);
}
