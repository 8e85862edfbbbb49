//! `run_layer` takes rows two at a time through `WeightStore::dot2_i8_two_rows` (the odd
//! last row alone) for a store with `PAIRED_ROWS`, one at a time otherwise: both give bit for
//! bit a row-by-row reference on odd and even widths, and every row is computed exactly once.

use firmware::inference::{forward, requantize, ActionQ, Scratch, WeightStore};
use policy_format::quant::builtin_image;
use policy_format::{Activation, ImageStore, PolicyView, TaskKind};
use std::cell::RefCell;

/// A slice store that records the first row of every pair call and every single-row call.
struct Recording<'a> {
    bytes: &'a [u8],
    pairs: RefCell<Vec<(usize, usize)>>,
    singles: RefCell<Vec<usize>>,
}

impl ImageStore for Recording<'_> {
    fn len(&self) -> usize {
        self.bytes.len()
    }
    fn read(&self, offset: usize, out: &mut [u8]) {
        self.bytes.read(offset, out)
    }
    fn byte(&self, offset: usize) -> u8 {
        self.bytes.byte(offset)
    }
}

impl WeightStore for Recording<'_> {
    const PAIRED_ROWS: bool = true;
    fn dot_i8(&self, offset: usize, x: &[i8]) -> i32 {
        self.bytes.dot_i8(offset, x)
    }
    fn dot2_i8(&self, offset: usize, a: &[i8], b: &[i8]) -> i32 {
        self.singles.borrow_mut().push(offset);
        self.bytes.dot2_i8(offset, a, b)
    }
    fn dot2_i8_two_rows(&self, offset: usize, stride: usize, a: &[i8], b: &[i8]) -> [i32; 2] {
        self.pairs.borrow_mut().push((offset, stride));
        [
            self.bytes.dot2_i8(offset, a, b),
            self.bytes.dot2_i8(offset + stride, a, b),
        ]
    }
}

/// The network one output channel at a time, straight from the view's accessors.
fn row_by_row(view: &PolicyView<&[u8]>, input: &[i8]) -> ActionQ {
    let mut x = input.to_vec();
    for layer in view.layers() {
        let w = view.weights(&layer);
        let inputs = layer.desc.inputs as usize;
        x = (0..layer.desc.outputs as usize)
            .map(|o| {
                let dot: i32 = w[o * inputs..(o + 1) * inputs]
                    .iter()
                    .zip(&x)
                    .map(|(&w, &v)| w as i32 * v as i32)
                    .sum();
                let acc = dot.wrapping_add(view.bias(&layer, o));
                let q = requantize(acc, view.multiplier(&layer, o), view.shift(&layer, o))
                    .saturating_add(layer.desc.acc_zp as i32)
                    .clamp(-128, 127) as i8;
                if layer.desc.activation == Activation::Elu {
                    view.lut(&layer, q)
                } else {
                    q
                }
            })
            .collect();
    }
    ActionQ {
        r: x[0].max(0),
        phi: x[1].max(-127),
    }
}

fn inputs(len: usize, seed: u64) -> Vec<i8> {
    let mut s = seed | 1;
    (0..len)
        .map(|i| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            match i % 7 {
                0 => -128,
                1 => 127,
                _ => s as i8,
            }
        })
        .collect()
}

#[test]
fn pairs_and_the_odd_row_match_a_row_by_row_reference() {
    let shapes: [&[usize]; 4] = [&[5], &[7, 3], &[32, 16], &[1]];
    for (i, hidden) in shapes.iter().enumerate() {
        let image = builtin_image(TaskKind::Graph, hidden, 7 + i as u64).unwrap();
        let store = Recording {
            bytes: &image,
            pairs: RefCell::default(),
            singles: RefCell::default(),
        };
        let view = PolicyView::parse(&store).unwrap();
        let plain = PolicyView::parse(image.as_slice()).unwrap();
        let x = inputs(view.meta().obs.input_len(), 3 + i as u64);
        let mut scratch = Scratch::<64>::default();
        for split in [0, 23, 101, x.len()] {
            let (a, b) = x.split_at(split);
            let want = row_by_row(&plain, &x);
            let paired = forward(&view, (a, b), &mut scratch);
            assert_eq!(paired, want, "{hidden:?} split at {split}, in pairs");
            let single = forward(&plain, (a, b), &mut scratch);
            assert_eq!(
                single, want,
                "{hidden:?} split at {split}, one row at a time"
            );
        }
        // Every row once per pass: pairs start at even rows, stride one row; singles are
        // the odd last rows.
        let (pairs, singles) = (store.pairs.take(), store.singles.take());
        let mut rows: Vec<usize> = singles.clone();
        for &(offset, stride) in &pairs {
            rows.extend([offset, offset + stride]);
        }
        rows.sort_unstable();
        let mut want = Vec::new();
        let mut want_singles = Vec::new();
        for layer in plain.layers() {
            let outputs = layer.desc.outputs as usize;
            want.extend((0..outputs).map(|o| layer.row(o)));
            if outputs % 2 == 1 {
                want_singles.push(layer.row(outputs - 1));
            }
        }
        let mut want: Vec<usize> = (0..4).flat_map(|_| want.clone()).collect();
        want.sort_unstable();
        assert_eq!(rows, want, "{hidden:?}: every row once per pass");
        let want_singles: Vec<usize> = (0..4).flat_map(|_| want_singles.clone()).collect();
        assert_eq!(
            singles, want_singles,
            "{hidden:?}: only odd last rows alone"
        );
    }
}
