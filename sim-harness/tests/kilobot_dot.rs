//! The harness's vectorised weight kernel gives exactly the firmware's slice kernel's sums.

use firmware::inference::WeightStore;
use proptest::prelude::*;
use sim_harness::kilobot::hal::dot_i8_lanes;
use sim_harness::kilobot::SharedImage;

proptest! {
    #[test]
    fn lanes_kernel_matches_the_firmware_kernel(
        image in proptest::collection::vec(any::<u8>(), 0..1200),
        x in proptest::collection::vec(any::<i8>(), 0..1100),
        offset in 0usize..200,
    ) {
        let firmware = image.as_slice().dot_i8(offset, &x);
        let shared = SharedImage::new(&image).dot_i8(offset, &x);
        prop_assert_eq!(shared, firmware);
        let w = image.get(offset..).unwrap_or(&[]);
        let n = w.len().min(x.len());
        prop_assert_eq!(dot_i8_lanes(&w[..n], &x[..n]), image.as_slice().dot_i8(offset, &x[..n]));
    }
}

#[test]
fn extreme_values_sum_exactly() {
    let w = vec![0x80u8; 1024];
    let x = vec![-128i8; 1024];
    assert_eq!(dot_i8_lanes(&w, &x), 1024 * 16384);
    let image = SharedImage::new(&w);
    assert_eq!(image.dot_i8(0, &x), w.as_slice().dot_i8(0, &x));
}
