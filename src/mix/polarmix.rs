//! PolarMix as mmdet3d's `PolarMix` transform computes it (`polar_mix_transform` in
//! mmdet3d/datasets/transforms/transforms_3d.py, docs/mixing.md): with probability `swap_ratio`
//! the half plane of azimuth start < yaw < start + π comes from the mix scan, then with probability
//! `rotate_paste_ratio` the mix scan's points of the instance classes are appended three times —
//! as they are and rotated about z by u₁·2π/3 and by (u₂ + 1)·2π/3. The draws, their order, the
//! comparisons, the f32 rounding of the angles and the point order are the reference's.

use super::Picks;
use crate::core::rng::Rng;
use crate::core::scan::Scan;
use crate::geometry::angles::azimuth;
use serde::Serialize;
use std::f64::consts::PI;

/// PolarMix's parameters, with mmdet3d's names and defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct PolarMixParams {
    /// probability of the half-plane swap (mmdet3d: `swap_ratio`, default 0.5)
    pub swap_ratio: f64,
    /// probability of the rotate-paste (mmdet3d: `rotate_paste_ratio`, default 1.0)
    pub rotate_paste_ratio: f64,
    /// class indices (0 = ignore, 1..C) whose points are rotate-pasted, class by class in this order
    pub instance_classes: Vec<u8>,
}

impl PolarMixParams {
    /// mmdet3d's default `swap_ratio`.
    pub const SWAP_RATIO: f64 = 0.5;
    /// mmdet3d's default `rotate_paste_ratio`.
    pub const ROTATE_PASTE_RATIO: f64 = 1.0;

    /// mmdet3d's defaults with these instance classes (mmdet3d has no default for them).
    pub fn mmdet3d(instance_classes: Vec<u8>) -> Self {
        PolarMixParams {
            swap_ratio: Self::SWAP_RATIO,
            rotate_paste_ratio: Self::ROTATE_PASTE_RATIO,
            instance_classes,
        }
    }
}

/// What one PolarMix output drew and did, for `mix.jsonl` (enough to replay it).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PolarRecord {
    /// the swap probability used ([`PolarMixParams::swap_ratio`])
    pub swap_ratio: f64,
    /// the rotate-paste probability used ([`PolarMixParams::rotate_paste_ratio`])
    pub rotate_paste_ratio: f64,
    /// the class indices rotate-pasted, in paste order
    pub instance_classes: Vec<u8>,
    /// every number drawn for this output, in draw order (the reference's `np.random.random()`)
    pub draws: Vec<f64>,
    /// the first draw < swap_ratio
    pub swapped: bool,
    /// the sector draw: start = (u − 1)·π (only drawn when swapped)
    #[serde(skip_serializing_if = "Option::is_none")]
    pub u: Option<f64>,
    /// [start, end = start + π] in radians (f64, compared after rounding to f32)
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sector_rad: Option<[f64; 2]>,
    /// the next draw < rotate_paste_ratio
    pub pasted: bool,
    /// the rotation draws (only drawn when pasted)
    #[serde(skip_serializing_if = "Option::is_none")]
    pub u1: Option<f64>,
    /// the second rotation draw, after u1: ω₂ = (u₂ + 1)·π·2/3 (only drawn when pasted)
    #[serde(skip_serializing_if = "Option::is_none")]
    pub u2: Option<f64>,
    /// [u₁·π·2/3, (u₂ + 1)·π·2/3] in radians (f64, rounded to f32 before use)
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rotations_rad: Option<[f64; 2]>,
    /// points of the instance classes in the mix scan (each of the three copies has this many)
    pub instance_points: usize,
}

/// The reference's yaw of a point: −atan2(y, x) in f32.
#[inline]
fn yaw(x: f32, y: f32) -> f32 {
    -azimuth(x, y)
}

/// (sin, cos) of an angle as the reference applies it: the angle rounded to f32 (a float32
/// tensor), its sine and cosine correctly rounded to f32 (evaluated in f64, rounded once).
fn sin_cos_f32(angle: f64) -> (f32, f32) {
    let a = angle as f32 as f64;
    (a.sin() as f32, a.cos() as f32)
}

/// One PolarMix output: `input` (mmdet3d's `input_dict`) mixed with `mix` (its `mix_results`),
/// drawing from `rng` exactly as the reference draws from `np.random`. `input_is_a` says which of
/// the pair `input` is, for the provenance. Returns the scan, its provenance (rotated copies count
/// as coming from `mix`) and the record of the draws.
pub fn polarmix_one(
    input: &Scan,
    mix: &Scan,
    params: &PolarMixParams,
    class_of: &dyn Fn(u32) -> Option<u8>,
    rng: &mut Rng,
    input_is_a: bool,
) -> (Scan, Picks, PolarRecord) {
    polarmix_drawn(input, mix, params, class_of, &mut || rng.f64(), input_is_a)
}

/// [`polarmix_one`] drawing its uniform numbers in [0, 1) from `draw`, in the reference's order
/// (the swap draw, its sector draw when swapped, the paste draw, its two rotation draws when
/// pasted): given `np.random.random`'s numbers, it is mmdet3d's transform for the same state.
pub fn polarmix_drawn(
    input: &Scan,
    mix: &Scan,
    params: &PolarMixParams,
    class_of: &dyn Fn(u32) -> Option<u8>,
    draw: &mut dyn FnMut() -> f64,
    input_is_a: bool,
) -> (Scan, Picks, PolarRecord) {
    let mut rec = PolarRecord {
        swap_ratio: params.swap_ratio,
        rotate_paste_ratio: params.rotate_paste_ratio,
        instance_classes: params.instance_classes.clone(),
        draws: Vec::new(),
        swapped: false,
        u: None,
        sector_rad: None,
        pasted: false,
        u1: None,
        u2: None,
        rotations_rad: None,
        instance_points: 0,
    };
    let mut draw = |rec: &mut PolarRecord| {
        let v = draw();
        rec.draws.push(v);
        v
    };
    // provenance: `input` is A when input_is_a, `mix` is then B
    let (input_b, mix_b) = (!input_is_a, input_is_a);
    let mut picks = Picks::default();

    // 1. swap: A keeps yaw <= start or yaw >= end, B gives start < yaw < end; torch compares the
    // f32 yaw with the f64 angles cast to f32
    let r = draw(&mut rec);
    if r < params.swap_ratio {
        let u = draw(&mut rec);
        let start = (u - 1.0) * PI;
        let end = start + PI;
        rec.swapped = true;
        rec.u = Some(u);
        rec.sector_rad = Some([start, end]);
        let (s, e) = (start as f32, end as f32);
        for i in 0..input.len() {
            let t = yaw(input.x[i], input.y[i]);
            if t <= s || t >= e {
                picks.push_run(input_b, i, 1);
            }
        }
        for i in 0..mix.len() {
            let t = yaw(mix.x[i], mix.y[i]);
            if s < t && t < e {
                picks.push_run(mix_b, i, 1);
            }
        }
    } else {
        picks.push_run(input_b, 0, input.len());
    }

    // 2. rotate-paste: the mix scan's points of each instance class in turn, then two rotated copies
    let r = draw(&mut rec);
    let mut rotations = None;
    let mut instances = Vec::new();
    if r < params.rotate_paste_ratio {
        let labels = mix.labels.as_deref().unwrap_or(&[]);
        for &c in &params.instance_classes {
            instances.extend((0..labels.len()).filter(|&i| class_of(labels[i]) == Some(c)));
        }
        let u1 = draw(&mut rec);
        let u2 = draw(&mut rec);
        // as the reference writes them: u * np.pi * 2 / 3, evaluated left to right in f64
        let angles = [u1 * PI * 2.0 / 3.0, (u2 + 1.0) * PI * 2.0 / 3.0];
        rec.pasted = true;
        rec.u1 = Some(u1);
        rec.u2 = Some(u2);
        rec.rotations_rad = Some(angles);
        rec.instance_points = instances.len();
        for _ in 0..3 {
            for &i in &instances {
                picks.push_run(mix_b, i, 1);
            }
        }
        rotations = Some(angles);
    }

    let (a, b) = if input_is_a {
        (input, mix)
    } else {
        (mix, input)
    };
    let mut out = picks.gather(a, b);
    if let Some(angles) = rotations {
        // LiDARPoints.rotate(angle): xyz @ R_T with R_T = [[c, s, 0], [−s, c, 0], [0, 0, 1]],
        // i.e. x' = x·c − y·s, y' = x·s + y·c, z' = z; the attributes are untouched
        let n = instances.len();
        let base = out.len() - 3 * n;
        for (k, &angle) in angles.iter().enumerate() {
            let (s, c) = sin_cos_f32(angle);
            for j in base + (k + 1) * n..base + (k + 2) * n {
                let (x, y) = (out.x[j], out.y[j]);
                out.x[j] = x * c - y * s;
                out.y[j] = x * s + y * c;
            }
        }
    }
    (out, picks, rec)
}
