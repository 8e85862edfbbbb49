//! The fixed-point histogram against an f64 reference of the paper's formula.

use firmware::histogram::{gaussian_q16, mm_to_q8, units_to_q8, HistogramSpec};
use policy_format::{ObservationSpec, TaskKind};
use proptest::prelude::*;

/// The paper's u^i in f64.
fn reference(distances: &[f64], k: usize, d: f64, sigma: f64) -> Vec<f64> {
    let centres: Vec<f64> = (0..k).map(|i| i as f64 * d / (k as f64 - 1.0)).collect();
    let mut u = vec![0.0; k];
    for &x in distances.iter().filter(|&&x| (0.0..=d).contains(&x)) {
        for (slot, mu) in u.iter_mut().zip(&centres) {
            *slot += (-(x - mu).powi(2) / (2.0 * sigma * sigma)).exp();
        }
    }
    let total: f64 = u.iter().sum();
    if total > 0.0 {
        u.iter_mut().for_each(|v| *v /= total);
    }
    u
}

/// Stated tolerance: each bin within 1.5 Q7 steps (0.0118) of the f64 histogram.
const TOLERANCE: f64 = 1.5 / 127.0;

fn check(distances: &[f64], obs: &ObservationSpec) {
    let spec = HistogramSpec::new(obs);
    let mut out = vec![0i8; spec.bins()];
    spec.fill(distances.iter().map(|&x| units_to_q8(x as f32)), &mut out);
    // Reference on the same Q8-rounded distances: the input rounding is the caller's.
    let rounded: Vec<f64> = distances
        .iter()
        .map(|&x| units_to_q8(x as f32) as f64 / 256.0)
        .collect();
    let want = reference(
        &rounded,
        spec.bins(),
        obs.comm_radius_q8 as f64 / 256.0,
        obs.sigma_q8 as f64 / 256.0,
    );
    for (k, (&got, &w)) in out.iter().zip(&want).enumerate() {
        let err = (got as f64 / 127.0 - w).abs();
        assert!(
            err <= TOLERANCE,
            "bin {k}: got {got} ({}), want {w:.4}, distances {distances:?}",
            got as f64 / 127.0
        );
    }
}

proptest! {
    #[test]
    fn matches_f64_reference(distances in prop::collection::vec(0.0f64..6.0, 0..12)) {
        check(&distances, &ObservationSpec::paper(TaskKind::Graph));
    }

    #[test]
    fn matches_reference_for_other_specs(
        distances in prop::collection::vec(0.0f64..6.0, 1..6),
        bins in 2u8..32,
        sigma_q8 in 32u16..160,
    ) {
        // The kernel is cut at 4.5σ, so the spec must put a centre within σ of every
        // distance (spacing <= 2σ), as the paper's (0.2 vs 0.25) does.
        prop_assume!(4.0 / (bins as f64 - 1.0) <= 2.0 * sigma_q8 as f64 / 256.0);
        let mut obs = ObservationSpec::paper(TaskKind::Graph);
        obs.bins = bins;
        obs.sigma_q8 = sigma_q8;
        check(&distances, &obs);
    }
}

#[test]
fn empty_and_out_of_range_give_all_zeros() {
    let spec = HistogramSpec::new(&ObservationSpec::paper(TaskKind::Graph));
    let mut out = [5i8; 21];
    spec.fill([], &mut out);
    assert_eq!(out, [0; 21]);
    out = [5; 21];
    spec.fill([units_to_q8(4.01), units_to_q8(9.0)], &mut out);
    assert_eq!(out, [0; 21]);
}

#[test]
fn one_neighbour_on_a_centre_peaks_there_and_sums_to_one() {
    let spec = HistogramSpec::new(&ObservationSpec::paper(TaskKind::Graph));
    let mut out = [0i8; 21];
    spec.fill([units_to_q8(2.0)], &mut out); // centre 10
    let peak = out.iter().enumerate().max_by_key(|(_, &v)| v).unwrap().0;
    assert_eq!(peak, 10);
    let sum: i32 = out.iter().map(|&v| v as i32).sum();
    assert!((sum - 127).abs() <= 3, "sum {sum}");
}

#[test]
fn gaussian_table_matches_exp() {
    for t_q8 in 0..1300u32 {
        let t = t_q8 as f64 / 256.0;
        let want = (-(t * t) / 2.0).exp();
        let got = gaussian_q16(t_q8) as f64 / 65535.0;
        assert!((got - want).abs() < 2.5e-3, "t={t}: {got} vs {want}");
    }
}

#[test]
fn millimetres_map_onto_the_comm_radius() {
    let obs = ObservationSpec::paper(TaskKind::Graph);
    assert_eq!(mm_to_q8(70, &obs), 1024);
    assert_eq!(mm_to_q8(35, &obs), 512);
    assert_eq!(mm_to_q8(0, &obs), 0);
    assert_eq!(mm_to_q8(u16::MAX, &obs), u16::MAX); // saturates
}
