//! Model inputs: the range-view image (semantic-kitti-api's projection, exactly `convert`'s) or
//! the point list, with the channels chosen from range, x, y, z, intensity and normalised as
//! RangeNet++ and SalsaNext do: (v − mean) / std per channel in f32, then (range view) multiplied
//! by the filled-pixel mask so that empty pixels are 0.

use crate::core::scan::Scan;
use crate::geometry::range_image::RangeImage;

/// One input channel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Channel {
    /// the range ‖(x, y, z)‖ in metres (the range image's depth)
    Range,
    /// x in metres (forward)
    X,
    /// y in metres (left)
    Y,
    /// z in metres (up)
    Z,
    /// the intensity as stored (KITTI remission 0..1, nuScenes 0..255)
    Intensity,
}

impl Channel {
    /// The channel named `s` (`range` or `depth`, `x`, `y`, `z`, `intensity` or `remission`;
    /// surrounding spaces ignored), or None for any other name.
    pub fn parse(s: &str) -> Option<Channel> {
        Some(match s.trim() {
            "range" | "depth" => Channel::Range,
            "x" => Channel::X,
            "y" => Channel::Y,
            "z" => Channel::Z,
            "intensity" | "remission" => Channel::Intensity,
            _ => return None,
        })
    }
}

/// The channels and their normalisation.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Normalise {
    /// the model's input channels, in their order
    pub channels: Vec<Channel>,
    /// one per channel (0 for raw values)
    pub mean: Vec<f32>,
    /// one per channel (1 for raw values)
    pub std: Vec<f32>,
}

/// RangeNet++'s published SemanticKITTI sensor means and stds (its `arch_cfg.yaml`
/// `img_means` / `img_stds`), channels range, x, y, z, remission.
pub const RANGENET_MEAN: [f32; 5] = [12.12, 10.88, 0.23, -1.04, 0.21];
/// RangeNet++'s stds, in the channel order of [`RANGENET_MEAN`].
pub const RANGENET_STD: [f32; 5] = [12.32, 11.47, 6.91, 0.86, 0.16];

/// Every channel, in the order of the planes of [`RangeImage::channels`] and of `rangenet`.
pub const ALL_CHANNELS: [Channel; 5] = [
    Channel::Range,
    Channel::X,
    Channel::Y,
    Channel::Z,
    Channel::Intensity,
];

impl Normalise {
    /// Preset `rangenet`: range, x, y, z, intensity with RangeNet++'s means and stds.
    pub fn rangenet() -> Self {
        Normalise {
            channels: ALL_CHANNELS.to_vec(),
            mean: RANGENET_MEAN.to_vec(),
            std: RANGENET_STD.to_vec(),
        }
    }
    /// Raw values of `channels`.
    pub fn raw(channels: Vec<Channel>) -> Self {
        let n = channels.len();
        Normalise {
            channels,
            mean: vec![0.0; n],
            std: vec![1.0; n],
        }
    }

    /// The [C, H, W] input of one image and its [H, W] mask (1 where a point owns the pixel),
    /// appended to `input` and `mask`: each plane's value is its owner's, −1 where empty (the
    /// planes of [`RangeImage::channels`]), normalised and masked in the same pass.
    pub fn range_view(
        &self,
        img: &RangeImage,
        scan: &Scan,
        input: &mut Vec<f32>,
        mask: &mut Vec<f32>,
    ) {
        crate::geometry::fastmath::vectorised(
            #[inline(always)]
            || self.range_view_impl(img, scan, input, mask),
        )
    }
    #[inline(always)]
    fn range_view_impl(
        &self,
        img: &RangeImage,
        scan: &Scan,
        input: &mut Vec<f32>,
        mask: &mut Vec<f32>,
    ) {
        let hw = img.height * img.width;
        assert_eq!(img.index.len(), hw);
        input.reserve(self.channels.len() * hw);
        mask.reserve(hw);
        for (k, c) in self.channels.iter().enumerate() {
            let source: &[f32] = match c {
                Channel::Range => &img.depth,
                Channel::X => &scan.x,
                Channel::Y => &scan.y,
                Channel::Z => &scan.z,
                Channel::Intensity => &scan.intensity,
            };
            let (mean, std) = (self.mean[k], self.std[k]);
            // an empty pixel's index (−1) is out of bounds
            input.extend(img.index.iter().map(|&o| {
                let v = source.get(o as usize).copied().unwrap_or(-1.0);
                (v - mean) / std * ((o >= 0) as u8 as f32)
            }));
        }
        mask.extend(img.index.iter().map(|&o| (o >= 0) as u8 as f32));
    }

    /// The [N, C] input of a scan's points (range = ‖(x, y, z)‖ in f32), appended to `input`.
    pub fn points(&self, scan: &Scan, input: &mut Vec<f32>) {
        input.reserve(scan.len() * self.channels.len());
        for i in 0..scan.len() {
            for (k, c) in self.channels.iter().enumerate() {
                let v = match c {
                    Channel::Range => {
                        let (x, y, z) = (scan.x[i], scan.y[i], scan.z[i]);
                        (x * x + y * y + z * z).sqrt()
                    }
                    Channel::X => scan.x[i],
                    Channel::Y => scan.y[i],
                    Channel::Z => scan.z[i],
                    Channel::Intensity => scan.intensity[i],
                };
                input.push((v - self.mean[k]) / self.std[k]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::range_image::{project, RangeSpec};

    /// The fused pass gives, bit for bit, the planes of `RangeImage::channels` normalised as
    /// (v − mean) / std · mask, for any choice and order of channels.
    #[test]
    fn range_view_is_the_channels_normalised_and_masked() {
        let n = 3000;
        let f = |i: usize, a: f32| (i as f32 * a).sin() * 30.0;
        let scan = Scan {
            x: (0..n).map(|i| f(i, 0.37)).collect(),
            y: (0..n).map(|i| f(i, 0.91)).collect(),
            z: (0..n).map(|i| f(i, 0.13) / 10.0).collect(),
            intensity: (0..n).map(|i| (i % 7) as f32 / 7.0).collect(),
            ..Scan::default()
        };
        let spec = RangeSpec {
            height: 16,
            width: 128,
            ..crate::input::presets::range(crate::core::kind::Kind::SemanticKitti)
        };
        let img = project(&scan, &spec);
        let hw = 16 * 128;
        let planes = img.channels(&scan);
        let m: Vec<f32> = img.index.iter().map(|&o| (o >= 0) as u8 as f32).collect();
        assert!(m.contains(&0.0) && m.contains(&1.0));
        for norm in [
            Normalise::rangenet(),
            Normalise {
                channels: vec![Channel::Intensity, Channel::Range, Channel::Z],
                mean: vec![0.5, 10.0, -1.0],
                std: vec![0.25, 7.0, 3.0],
            },
        ] {
            let (mut input, mut mask) = (vec![7.0], Vec::new());
            norm.range_view(&img, &scan, &mut input, &mut mask);
            let mut want = vec![7.0];
            for (k, c) in norm.channels.iter().enumerate() {
                // the planes of `channels` are in the order of ALL_CHANNELS
                let p = ALL_CHANNELS.iter().position(|a| a == c).unwrap();
                let plane = &planes[p * hw..(p + 1) * hw];
                let (mean, std) = (norm.mean[k], norm.std[k]);
                want.extend(plane.iter().zip(&m).map(|(&v, &m)| (v - mean) / std * m));
            }
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&input), bits(&want));
            assert_eq!(mask, m);
        }
    }
}
