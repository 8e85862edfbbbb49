//! `avr-report`: sizes, RAM, cycles and symbols of the robot build, against the budgets.
//!
//! Budgets (exit code 1, with the reasons on stderr, when one is broken):
//! - `code_bytes` (text + data of the robot ELF, which holds no policy) ≤ the policy region's
//!   address 0x4800 (18432), so the firmware never overlaps the policy;
//! - `flash_bytes` = code + the default-size policy image (graph task), reported: the
//!   "about 20 KB" budget for code and weights exists to leave kilolib its 7 KB, and the
//!   program that shares flash with kilolib is the C example below, so that is where the
//!   budget is checked. The standalone firmware owns the whole 28 KB; what it must respect
//!   is the region boundary.
//! - `libkilopolicy.a` defines no interrupt vector (`__vector_*`) and none of kilolib's names
//!   (`avr-nm`; `kilopolicy_archive_symbols` counts what was checked), and the ELFs that need
//!   a vector define it (the robot's Timer0 tick, the bench's and kernel's Timer1 counter);
//! - the kilolib link-test stand-in is kilolib's size (its blank program: 7,042 B text, 12 B
//!   data, 98 B bss, as kilolib's) and refuses a program defining kilolib's Timer0 vector;
//! - the C example (built by its `build.sh` against the stand-in, so kilolib's footprint is
//!   in the figure) fits below the bootloader at 0x7000 and leaves at least 2 KB there
//!   (`KILOLIB_ROOM_BUDGET`) with every shipped policy, the largest (localization) included;
//!   the room left with each is printed; its policy-region variant ends below the region at
//!   0x4800;
//! - `ram_static_bytes + stack_peak_bytes` ≤ 1024;
//! - no symbol containing "panic" in any ELF;
//! - the kernel self-tests passed (the dot products, and the per-channel arithmetic against
//!   the portable code) and the bench reported its figures;
//! - `step_cycles` (the worst control step of the bench, everything included) ≤ 200000;
//! - `cycles_per_mac` ≤ 10.5 (the pair kernel measures 10.15 with the built-in image);
//! - the streaming actor (the `bench_streaming` ELF: a frame encoder of 7 codes per frame,
//!   then 32 → 16 → 2, on the same firmware as the dense bench): its worst step
//!   ≤ 90000 cycles, and the static RAM with its stack peak ≤ 1024 B.
//!
//! `cycles_per_mac` is the cycles spent inside the dot products of one control step (each
//! `WeightStore::dot2_i8_two_rows` and `dot2_i8` call timed with Timer1, the timer's own cost
//! taken out) divided by that step's MACs: the kernel, its per-call overhead and range checks
//! included; requantization, activation and the rest of the step excluded (they are in
//! `step_cycles`).

use crate::artifacts::avr_build;
use crate::kilolib::{
    build_calibrate_bot, build_example, build_standin, check_archive, default_policy_header,
    run_abi_test, shipped_policies, standin_refuses_vector_clash, streaming_library, KILOLIB_BLANK,
};
use crate::{defines_symbol, fields, number, panic_symbols, simavr, sizes, Failure};
use serde_json::{json, Map, Value};

const CODE_BUDGET: u64 = policy_format::KILOBOT_POLICY_ADDR as u64;
/// kilolib's bootloader starts here: a kilolib program's text and data end below it.
const BOOTLOADER_ADDR: u64 = 0x7000;
/// Flash a kilolib program leaves free below the bootloader, with any shipped policy.
const KILOLIB_ROOM_BUDGET: u64 = 2048;
const RAM_BUDGET: u64 = 1024;
/// The calibration program's static RAM (its 300 samples, kilolib's state): what leaves
/// 512 B of the 2 KB for the stack.
const CALIBRATE_RAM_BUDGET: u64 = 1536;
const STEP_CYCLES_BUDGET: u64 = 200_000;
const CYCLES_PER_MAC_BUDGET: f64 = 10.5;
/// The streaming actor's step: its MACs are 42% of the dense actor's, and its step about
/// two thirds (the histogram and per-channel work are the same).
const STREAMING_STEP_CYCLES_BUDGET: u64 = 90_000;

/// Builds, measures, prints; true when every budget holds.
pub fn avr_report(json: bool) -> Result<bool, Failure> {
    let art = avr_build()?;
    let (robot, bench, kernel) = (&art.robot_elf, &art.bench_elf, &art.kernel_elf);
    let (text, data, bss) = sizes(robot)?;
    let kernel_text = simavr(kernel)?;
    let kernel_out = fields(&kernel_text);
    let bench_out = fields(&simavr(bench)?);
    let streaming_out = fields(&simavr(&art.bench_streaming_elf)?);
    let calibration_out = fields(&simavr(&art.bench_calibration_elf)?);
    let archive = check_archive(&art.kilopolicy_lib)?;
    eprintln!(
        "libkilopolicy.a: {} defined symbols checked, {} interrupt vectors or kilolib names{}",
        archive.symbols,
        archive.forbidden.len(),
        if archive.forbidden.is_empty() {
            String::new()
        } else {
            format!(": {}", archive.forbidden.join(", "))
        }
    );
    let mut missing_vectors = Vec::new();
    for (elf, vector) in [
        (robot, "__vector_14"),
        (bench, "__vector_13"),
        (&art.bench_streaming_elf, "__vector_13"),
        (&art.bench_calibration_elf, "__vector_13"),
        (kernel, "__vector_13"),
    ] {
        if !defines_symbol(elf, vector)? {
            missing_vectors.push(format!("{} lacks {vector}", elf.display()));
        }
    }
    let standin = build_standin(&art)?;
    let clash_refused = standin_refuses_vector_clash(&art, &standin)?;
    let default_dir = default_policy_header(&art)?;
    let example = build_example(&art, &standin, &default_dir, "policy_bot", "")?;
    let region = build_example(
        &art,
        &standin,
        &default_dir,
        "policy_bot_region",
        "-DKP_POLICY_IN_REGION",
    )?;
    let stored_rates = build_example(
        &art,
        &standin,
        &default_dir,
        "policy_bot_stored_rates",
        "-DKP_STORED_RATES",
    )?;
    let calibrate = build_calibrate_bot(&art, &standin)?;
    let mut shipped = Vec::new();
    for p in shipped_policies(&art)? {
        let built = build_example(
            &art,
            &standin,
            &p.header_dir,
            &format!("policy_bot_{}", p.name),
            "",
        )?;
        let graph = std::fs::read(root_policy(&p.name))
            .ok()
            .and_then(|b| {
                policy_format::PolicyView::parse(b.as_slice())
                    .ok()
                    .map(|v| v.meta().task == policy_format::TaskKind::Graph)
            })
            .unwrap_or(false);
        shipped.push((p, built.flash, graph));
    }
    let streaming_lib = streaming_library(&art, &standin)?;
    let abi = fields(&run_abi_test(&art)?);
    let abi_test = abi.get("abi_test").cloned();
    let mut panics = Vec::new();
    for elf in [
        robot,
        bench,
        &art.bench_streaming_elf,
        &art.bench_calibration_elf,
        kernel,
        &art.fitl_elf,
        &example.elf,
        &calibrate.elf,
    ] {
        panics.extend(panic_symbols(elf)?);
    }
    let policy_bytes = std::fs::metadata(&art.default_policy)
        .map(|m| m.len())
        .unwrap_or(0);

    let code = text + data;
    let flash = code + policy_bytes;
    let ram_static = data + bss;
    let stack_peak = number(&bench_out, "stack_peak");
    let step_cycles = number(&bench_out, "step_cycles");
    let macs = number(&bench_out, "macs");
    let dot_cycles = number(&bench_out, "dot_cycles");
    let cycles_per_mac = match (dot_cycles, macs) {
        (Some(c), Some(m)) if m > 0 => Some((c as f64 / m as f64 * 100.0).round() / 100.0),
        _ => None,
    };
    let selftest = kernel_out.get("dot_selftest").cloned();
    let requant_selftest = kernel_out.get("requant_selftest").cloned();
    let streaming_step = number(&streaming_out, "step_cycles");
    let streaming_stack = number(&streaming_out, "stack_peak");
    let streaming_bytes = policy_format::quant::builtin_streaming_image(
        policy_format::TaskKind::Graph,
        policy_format::FIRMWARE_STREAMING_CODE_WIDTH,
        &policy_format::FIRMWARE_ACTOR_HIDDEN,
        0x4B50_4F4C_0001,
    )
    .map(|b| b.len())
    .ok();

    let mut broken = Vec::new();
    if code > CODE_BUDGET {
        broken.push(format!(
            "code {code} B overlaps the policy region at {CODE_BUDGET:#x}"
        ));
    }
    if !archive.forbidden.is_empty() {
        broken.push(format!(
            "libkilopolicy.a defines {}",
            archive.forbidden.join(", ")
        ));
    }
    broken.extend(missing_vectors);
    if standin.blank != KILOLIB_BLANK {
        broken.push(format!(
            "the kilolib stand-in's blank program is {:?} B (text, data, bss), kilolib's {:?}: \
             adjust the pads in robot-avr/kilopolicy/standin/kilolib_standin.c",
            standin.blank, KILOLIB_BLANK
        ));
    }
    if !clash_refused {
        broken.push(
            "the kilolib stand-in linked test/vector_clash.c (kilolib refuses it)".to_string(),
        );
    }
    if example.flash > BOOTLOADER_ADDR {
        broken.push(format!(
            "kilolib example {} B does not fit below the bootloader at {BOOTLOADER_ADDR:#x}",
            example.flash
        ));
    }
    if region.flash > CODE_BUDGET {
        broken.push(format!(
            "kilolib example reading the policy region is {} B, past the region at {CODE_BUDGET:#x}",
            region.flash
        ));
    }
    if calibrate.flash > BOOTLOADER_ADDR || calibrate.ram_static > CALIBRATE_RAM_BUDGET {
        broken.push(format!(
            "kilolib calibrate_bot is {} B flash (below {BOOTLOADER_ADDR:#x}) and {} B static \
             RAM (at most {CALIBRATE_RAM_BUDGET} B)",
            calibrate.flash, calibrate.ram_static
        ));
    }
    // The host answers 22 °/s for the bench's inputs
    // (firmware/tests/calibration.rs::the_avr_bench_inputs_give_22_deg_s_on_the_host).
    let calibration_rate = number(&calibration_out, "calibration_rate");
    if number(&calibration_out, "calibration_status") != Some(1) || calibration_rate != Some(22) {
        broken.push(format!(
            "the calibration bench in simavr did not measure 22 °/s as the host does: {calibration_out:?}"
        ));
    }
    if defines_symbol(&example.elf, "kp_calibrate_step")? {
        broken.push("policy_bot links the calibration it never calls".to_string());
    }
    let streaming_room = streaming_lib.check(BOOTLOADER_ADDR, KILOLIB_ROOM_BUDGET, &mut broken);
    for (p, flash, _) in &shipped {
        let room = BOOTLOADER_ADDR.saturating_sub(*flash);
        eprintln!(
            "kilolib example with policies/{}.kpol ({} B image): {flash} B text+data, {room} B \
             free below {BOOTLOADER_ADDR:#x} (budget: {KILOLIB_ROOM_BUDGET} B)",
            p.name, p.bytes,
        );
        if *flash > BOOTLOADER_ADDR {
            broken.push(format!(
                "kilolib example with policies/{}.kpol is {flash} B, past the bootloader at \
                 {BOOTLOADER_ADDR:#x}",
                p.name
            ));
        } else if room < KILOLIB_ROOM_BUDGET {
            broken.push(format!(
                "kilolib example with policies/{}.kpol leaves {room} B below {BOOTLOADER_ADDR:#x} \
                 (< {KILOLIB_ROOM_BUDGET} B)",
                p.name
            ));
        }
    }
    match stack_peak {
        Some(s) if ram_static + s > RAM_BUDGET => broken.push(format!(
            "RAM {ram_static} B static + {s} B stack = {} B > {RAM_BUDGET} B",
            ram_static + s
        )),
        Some(_) => {}
        None => broken.push(format!(
            "bench did not report its figures (output: {:?})",
            bench_out
        )),
    }
    if !panics.is_empty() {
        broken.push(format!("panic symbols linked: {}", panics.join(", ")));
    }
    if abi_test.as_deref() != Some("PASS") {
        let failed: Vec<String> = abi
            .iter()
            .filter(|(k, _)| k.as_str() != "abi_test")
            .map(|(k, v)| format!("{k}={v}"))
            .collect();
        broken.push(format!(
            "kilopolicy C ABI test: {} ({})",
            abi_test.as_deref().unwrap_or("no result"),
            failed.join(" ")
        ));
    }
    if selftest.as_deref() != Some("PASS") {
        broken.push(format!(
            "kernel self-test: {}",
            selftest.as_deref().unwrap_or("no result")
        ));
    }
    if requant_selftest.as_deref() != Some("PASS") {
        broken.push(format!(
            "requantization self-test: {}",
            requant_selftest.as_deref().unwrap_or("no result")
        ));
    }
    match step_cycles {
        Some(c) if c > STEP_CYCLES_BUDGET => {
            broken.push(format!("step_cycles {c} > {STEP_CYCLES_BUDGET}"))
        }
        Some(_) => {}
        None => broken.push("bench did not report step_cycles".to_string()),
    }
    match cycles_per_mac {
        Some(c) if c > CYCLES_PER_MAC_BUDGET => {
            broken.push(format!("cycles_per_mac {c} > {CYCLES_PER_MAC_BUDGET}"))
        }
        Some(_) => {}
        None => broken.push("bench did not report dot_cycles and macs".to_string()),
    }
    match streaming_step {
        Some(c) if c > STREAMING_STEP_CYCLES_BUDGET => broken.push(format!(
            "streaming_step_cycles {c} > {STREAMING_STEP_CYCLES_BUDGET}"
        )),
        Some(_) => {}
        None => broken.push(format!(
            "the streaming bench did not report its figures (output: {streaming_out:?})"
        )),
    }
    match streaming_stack {
        Some(st) if ram_static + st > RAM_BUDGET => broken.push(format!(
            "streaming bench RAM {ram_static} B static + {st} B stack = {} B > {RAM_BUDGET} B",
            ram_static + st
        )),
        Some(_) => {}
        None => broken.push("the streaming bench did not report stack_peak".to_string()),
    }
    let ok = broken.is_empty();

    // `kernel n=N cycles=C` lines: cycles of one dot product of N inputs, call included;
    // `two_rows n=N cycles=C`: two rows over the same N inputs in one call;
    // `two_rows_worst n=N cycles=C`: the same on inputs that overflow every 16-bit partial sum.
    let cycles_by_len = |prefix: &str| -> Map<String, Value> {
        kernel_text
            .lines()
            .filter(|l| l.trim_start().starts_with(prefix))
            .filter_map(|l| {
                let f = fields(l);
                Some((f.get("n")?.clone(), json!(number(&f, "cycles")?)))
            })
            .collect()
    };
    let kernel_cycles = cycles_by_len("kernel ");
    let two_row_cycles = cycles_by_len("two_rows ");
    let two_row_worst_cycles = cycles_by_len("two_rows_worst ");
    let calibration = json!({
        "calibration_rate": calibration_rate,
        "calibration_step_cycles": number(&calibration_out, "calibration_step_cycles"),
        "calibration_step_cycles_mean": number(&calibration_out, "calibration_step_cycles_mean"),
        "calibration_rx_cycles": number(&calibration_out, "calibration_rx_cycles"),
        "calibration_stack_peak_bytes": number(&calibration_out, "calibration_stack_peak"),
    });
    let streaming = json!({
        "history_bytes": number(&bench_out, "history_bytes"),
        "streaming_policy_bytes": streaming_bytes,
        "streaming_step_cycles": streaming_step,
        "streaming_step_cycles_mean": number(&streaming_out, "step_cycles_mean"),
        "streaming_macs": number(&streaming_out, "macs"),
        "streaming_dot_cycles": number(&streaming_out, "dot_cycles"),
        "streaming_stack_peak_bytes": streaming_stack,
        "streaming_history_bytes": number(&streaming_out, "history_bytes"),
        "kilolib_streaming_example_flash_bytes": streaming_lib.example.flash,
        "kilolib_streaming_example_headroom_bytes": streaming_room,
        "kilolib_streaming_image_bytes": streaming_lib.image_bytes,
        "kilopolicy_streaming_archive_symbols": streaming_lib.archive.symbols,
        "kilopolicy_streaming_archive_forbidden": streaming_lib.archive.forbidden,
        "kilopolicy_streaming_abi_test": streaming_lib.abi_test,
    });
    let mut report = json!({
        "code_bytes": code,
        "policy_region_addr": CODE_BUDGET,
        "default_policy_bytes": policy_bytes,
        "flash_bytes": flash,
        "kilolib_example_flash_bytes": example.flash,
        "kilolib_example_ram_static_bytes": example.ram_static,
        "kilolib_example_region_variant_bytes": region.flash,
        "kilolib_example_stored_rates_bytes": stored_rates.flash,
        "kilolib_example_headroom_bytes": BOOTLOADER_ADDR.saturating_sub(example.flash),
        "kilolib_calibrate_bot_flash_bytes": calibrate.flash,
        "kilolib_calibrate_bot_ram_static_bytes": calibrate.ram_static,
        "kilolib_shipped_policies": shipped.iter().map(|(p, flash, graph)| json!({
            "policy": p.name,
            "policy_bytes": p.bytes,
            "flash_bytes": flash,
            "headroom_bytes": BOOTLOADER_ADDR.saturating_sub(*flash),
            "graph_task": graph,
        })).collect::<Vec<_>>(),
        "kilolib_standin_blank": [standin.blank.0, standin.blank.1, standin.blank.2],
        "kilolib_standin_refuses_vector_clash": clash_refused,
        "kilopolicy_archive_symbols": archive.symbols,
        "kilopolicy_archive_forbidden": archive.forbidden,
        "ram_static_bytes": ram_static,
        "stack_peak_bytes": stack_peak,
        "stack_peak_boot_bytes": number(&bench_out, "stack_peak_boot"),
        "step_cycles": step_cycles,
        "step_cycles_mean": number(&bench_out, "step_cycles_mean"),
        "macs": macs,
        "dot_cycles": dot_cycles,
        "cycles_per_mac": cycles_per_mac,
        "rx_cycles": number(&bench_out, "rx_cycles"),
        "boot_cycles": number(&bench_out, "boot_cycles"),
        "dot_selftest": selftest,
        "requant_selftest": requant_selftest,
        "kilopolicy_abi_test": abi_test,
        "kernel_cycles_by_len": kernel_cycles,
        "two_row_kernel_cycles_by_len": two_row_cycles,
        "two_row_kernel_worst_cycles_by_len": two_row_worst_cycles,
        "elf": robot.display().to_string(),
        "kilolib_example_elf": example.elf.display().to_string(),
        "bench_elf": bench.display().to_string(),
        "kernel_elf": kernel.display().to_string(),
        "panic_symbols": panics.len(),
        "budgets_ok": ok,
        "budget_failures": broken,
    });
    if let (Value::Object(all), Value::Object(extra)) = (&mut report, streaming) {
        all.extend(extra);
    }
    if let (Value::Object(all), Value::Object(extra)) = (&mut report, calibration) {
        all.extend(extra);
    }
    if json {
        println!("{report}");
    } else {
        print_table(&report);
    }
    for b in &broken {
        eprintln!("budget exceeded: {b}");
    }
    Ok(ok)
}

fn print_table(report: &Value) {
    let show = |v: &Value| match v {
        Value::Null => "-".to_string(),
        Value::String(s) => s.clone(),
        other => other.to_string(),
    };
    let rows = [
        (
            "code_bytes",
            format!("firmware alone, below {CODE_BUDGET:#x}"),
        ),
        ("default_policy_bytes", "at 0x4800".to_string()),
        (
            "flash_bytes",
            "code + policy (standalone firmware)".to_string(),
        ),
        (
            "kilolib_example_flash_bytes",
            "C example + lib + policy + modelled kilolib".to_string(),
        ),
        (
            "kilolib_example_headroom_bytes",
            format!("below {BOOTLOADER_ADDR:#x}"),
        ),
        (
            "kilolib_example_region_variant_bytes",
            "reads 0x4800: must end below it".to_string(),
        ),
        (
            "kilolib_example_stored_rates_bytes",
            "with kp_set_rates from EEPROM (-DKP_STORED_RATES)".to_string(),
        ),
        (
            "kilopolicy_archive_symbols",
            "checked: no vector, no kilolib name".to_string(),
        ),
        (
            "kilolib_streaming_example_flash_bytes",
            "the same with libkilopolicy-streaming.a, streaming image".to_string(),
        ),
        (
            "kilolib_streaming_example_headroom_bytes",
            format!("below {BOOTLOADER_ADDR:#x}"),
        ),
        (
            "ram_static_bytes",
            format!("with stack, budget {RAM_BUDGET}"),
        ),
        ("stack_peak_bytes", String::new()),
        ("stack_peak_boot_bytes", "during boot".to_string()),
        ("step_cycles", format!("budget {STEP_CYCLES_BUDGET}")),
        ("step_cycles_mean", String::new()),
        ("macs", String::new()),
        ("dot_cycles", "per step".to_string()),
        ("cycles_per_mac", format!("budget {CYCLES_PER_MAC_BUDGET}")),
        ("history_bytes", "ring bytes the image uses".to_string()),
        (
            "streaming_policy_bytes",
            "streaming built-in image".to_string(),
        ),
        (
            "streaming_step_cycles",
            format!("budget {STREAMING_STEP_CYCLES_BUDGET}"),
        ),
        ("streaming_step_cycles_mean", String::new()),
        ("streaming_macs", "per step".to_string()),
        ("streaming_dot_cycles", "per step".to_string()),
        (
            "streaming_stack_peak_bytes",
            "with static RAM, budget 1024".to_string(),
        ),
        ("streaming_history_bytes", "codes in the ring".to_string()),
        ("rx_cycles", "one message".to_string()),
        ("boot_cycles", "image check".to_string()),
        ("dot_selftest", String::new()),
        (
            "requant_selftest",
            "channel arithmetic vs portable".to_string(),
        ),
        ("kilopolicy_abi_test", "C ABI in simavr".to_string()),
        ("panic_symbols", "must be 0".to_string()),
        ("budgets_ok", String::new()),
        ("elf", String::new()),
        ("bench_elf", String::new()),
    ];
    for (key, note) in rows {
        println!("{key:<36} {:>12}  {note}", show(&report[key]));
    }
}

fn root_policy(name: &str) -> std::path::PathBuf {
    crate::root().join("policies").join(format!("{name}.kpol"))
}
