//! Writing images (host only).

use crate::meta::{Activation, ImageMeta, LayerDesc, LayerScales};
use crate::{checksum::IMAGE_CRC, FormatError, PolicyView, HEADER_LEN, LUT_LEN, MAGIC};

/// One layer's arrays, owned.
#[derive(Debug, Clone, PartialEq)]
pub struct LayerData {
    /// Shape and quantization.
    pub desc: LayerDesc,
    /// Real scales (informational).
    pub scales: LayerScales,
    /// `outputs * inputs` int8, row-major per output channel.
    pub weights: Vec<i8>,
    /// Per output channel, at scale `in_scale * weight_scale[o]`, with `-in_zp * sum(W[o])` folded in.
    pub bias: Vec<i32>,
    /// Per output channel requantization multiplier (Q31).
    pub multiplier: Vec<i32>,
    /// Per output channel requantization shift.
    pub shift: Vec<i8>,
    /// ELU table (ELU layers only): entry `q as u8 ^ 0x80` maps pre-activation `q`.
    pub lut: Option<[i8; LUT_LEN]>,
}

/// An image in memory, ready to be written.
#[derive(Debug, Clone, PartialEq)]
pub struct PolicyImage {
    /// Task, observation and action specs and layer descriptions.
    pub meta: ImageMeta,
    /// The layers' arrays, in the same order as `meta.layers`.
    pub layers: Vec<LayerData>,
}

impl PolicyImage {
    /// Serializes the image (header, postcard metadata, blob, CRC) and checks the result
    /// parses, so a written image is always a readable one.
    pub fn to_bytes(&self) -> Result<Vec<u8>, FormatError> {
        let mut meta = self.meta.clone();
        meta.layers.clear();
        for l in &self.layers {
            meta.layers
                .push(l.desc)
                .map_err(|_| FormatError::CapacityExceeded {
                    what: crate::Limit::Layers,
                    needed: self.layers.len() as u32,
                    capacity: crate::MAX_LAYERS as u32,
                })?;
        }
        let mut meta_bytes = postcard::to_stdvec(&meta).map_err(|_| FormatError::MalformedMeta)?;
        let version = meta.layout.min_version();
        if version >= 2 {
            meta_bytes.push(meta.layout as u8);
        }
        for l in &self.layers {
            let scales = postcard::to_stdvec(&l.scales).map_err(|_| FormatError::MalformedMeta)?;
            meta_bytes.extend_from_slice(&scales);
        }
        if meta_bytes.len() > u16::MAX as usize {
            return Err(FormatError::MalformedMeta);
        }
        let mut blob = Vec::new();
        for (i, l) in self.layers.iter().enumerate() {
            let o = l.desc.outputs as usize;
            let shape = |expected: usize, found: usize| {
                if expected == found {
                    Ok(())
                } else {
                    Err(FormatError::ShapeMismatch {
                        layer: i as u8,
                        expected: expected as u32,
                        found: found as u32,
                    })
                }
            };
            shape(o * l.desc.inputs as usize, l.weights.len())?;
            shape(o, l.bias.len())?;
            shape(o, l.multiplier.len())?;
            shape(o, l.shift.len())?;
            blob.extend(l.weights.iter().map(|&w| w as u8));
            blob.extend(l.bias.iter().flat_map(|b| b.to_le_bytes()));
            blob.extend(l.multiplier.iter().flat_map(|m| m.to_le_bytes()));
            blob.extend(l.shift.iter().map(|&s| s as u8));
            match (l.desc.activation, &l.lut) {
                (Activation::Elu, Some(lut)) => blob.extend(lut.iter().map(|&v| v as u8)),
                (Activation::Linear, None) => {}
                _ => return Err(FormatError::MalformedMeta),
            }
        }
        let mut out = Vec::with_capacity(HEADER_LEN + meta_bytes.len() + blob.len() + 4);
        out.extend_from_slice(&MAGIC);
        out.extend_from_slice(&version.to_le_bytes());
        out.extend_from_slice(&(meta_bytes.len() as u16).to_le_bytes());
        out.extend_from_slice(&(blob.len() as u32).to_le_bytes());
        out.extend_from_slice(&meta_bytes);
        out.extend_from_slice(&blob);
        let crc = IMAGE_CRC.checksum(&out);
        out.extend_from_slice(&crc.to_le_bytes());
        PolicyView::parse(out.as_slice())?;
        Ok(out)
    }

    /// Copies a parsed image back into owned form.
    pub fn from_view(view: &PolicyView<&[u8]>) -> Self {
        let layers = view
            .layers()
            .map(|l| {
                let o = l.desc.outputs as usize;
                LayerData {
                    desc: *l.desc,
                    scales: view.scales(l.index).unwrap_or(LayerScales {
                        in_scale: 0.0,
                        acc_scale: 0.0,
                        out_scale: 0.0,
                    }),
                    weights: view.weights(&l).to_vec(),
                    bias: (0..o).map(|c| view.bias(&l, c)).collect(),
                    multiplier: (0..o).map(|c| view.multiplier(&l, c)).collect(),
                    shift: (0..o).map(|c| view.shift(&l, c)).collect(),
                    lut: match l.desc.activation {
                        Activation::Linear => None,
                        Activation::Elu => {
                            let mut t = [0i8; LUT_LEN];
                            for (i, v) in t.iter_mut().enumerate() {
                                *v = view.lut(&l, (i as u8 ^ 0x80) as i8);
                            }
                            Some(t)
                        }
                    },
                }
            })
            .collect();
        PolicyImage {
            meta: view.meta().clone(),
            layers,
        }
    }
}
