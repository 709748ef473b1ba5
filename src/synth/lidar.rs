//! A simulated spinning LiDAR ray-cast through a [`Scene`]: beams at fixed elevations, one firing
//! per azimuth column, range noise, dropped returns and remission by material. Points come out
//! beam after beam (top beam first), each beam sweeping azimuth from +180° to −180°, as a sensor
//! unrolls them. A sensor that reports missing returns (Ouster's organised clouds) gives them as
//! points at the origin instead of leaving them out.

use super::scene::{ground_material, Material, Object, Scene, Shape, EGO_Y};
use crate::core::rng::Rng;
use crate::geometry::range_image::RingOrder;
use crate::input::presets::SensorPreset;

/// A sensor model.
#[derive(Clone, Debug)]
pub struct Sensor {
    /// beam elevations in degrees, top first
    pub elevations: Vec<f32>,
    /// azimuth columns per revolution (firings per beam)
    pub columns: usize,
    /// mounting height above the ground, in metres
    pub height: f32,
    /// the farthest return, in metres; anything beyond is missing
    pub max_range: f32,
    /// standard deviation of the Gaussian range noise, in metres
    pub range_noise: f32,
    /// the chance that a return goes missing, scaled by 1 + range / 40 m
    pub drop_rate: f64,
    /// how the ring column numbers the beams
    pub ring_order: RingOrder,
    /// missing returns come out as points at the origin (x = y = z = 0), as Ouster's organised
    /// clouds give them, instead of being left out
    pub origin_returns: bool,
}

impl Sensor {
    /// 64 beams over +3°…−25°, like the HDL-64E of SemanticKITTI.
    pub fn hdl64() -> Self {
        Sensor {
            elevations: (0..64).map(|i| 3.0 - 28.0 * i as f32 / 63.0).collect(),
            columns: 2048,
            height: 1.73,
            max_range: 80.0,
            range_noise: 0.015,
            drop_rate: 0.02,
            ring_order: RingOrder::BottomFirst,
            origin_returns: false,
        }
    }
    /// 32 beams over +10°…−30°, like nuScenes' HDL-32E.
    pub fn hdl32() -> Self {
        Sensor {
            elevations: (0..32).map(|i| 10.0 - 40.0 * i as f32 / 31.0).collect(),
            columns: 1084,
            height: 1.84,
            max_range: 70.0,
            range_noise: 0.02,
            drop_rate: 0.02,
            ring_order: RingOrder::BottomFirst,
            origin_returns: false,
        }
    }
    /// A sensor preset ([`crate::input::presets::SENSORS`]): its beams at the preset's elevations
    /// (the maker's table, or evenly spread over its FOV), its columns and ring order; Ouster sensors (ring 0 at the top, organised clouds) give
    /// missing returns at the origin. Mounted at 1.73 m, 100 m range.
    pub fn preset(p: &SensorPreset) -> Self {
        Sensor::mounted(
            &p.beam_elevations(),
            p.width,
            p.ring,
            p.name.starts_with("os"),
        )
    }
    /// A sensor a file defines ([`crate::input::sensor::SensorDef`]): its beams, columns and ring order;
    /// mounted and noised as a preset.
    pub fn defined(d: &crate::input::sensor::SensorDef) -> Self {
        Sensor::mounted(&d.elevations, d.width, d.ring_order, d.origin_returns)
    }
    /// Beams at `elevations` (degrees, top first), mounted at 1.73 m, 100 m range.
    fn mounted(elevations: &[f64], columns: usize, ring_order: RingOrder, origin: bool) -> Self {
        Sensor {
            elevations: elevations.iter().map(|&e| e as f32).collect(),
            columns,
            height: 1.73,
            max_range: 100.0,
            range_noise: 0.015,
            drop_rate: 0.02,
            ring_order,
            origin_returns: origin,
        }
    }
}

/// One return.
#[derive(Clone, Copy, Debug)]
pub struct Hit {
    /// position in metres relative to the sensor (x forward, z up); the origin for a missing return
    pub p: [f32; 3],
    /// remission in [0, 0.99] (0 for a missing return)
    pub remission: f32,
    /// the surface hit: the object's, or the ground zone's
    pub material: Material,
    /// the object's instance id; 0 for the ground and for stuff
    pub instance: u16,
    /// the beam's ring: counted from the lowest beam, or from the top one for a
    /// [`RingOrder::TopFirst`] sensor
    pub ring: u16,
    /// false for a missing return given at the origin ([`Sensor::origin_returns`])
    pub returned: bool,
}

#[inline]
fn intersect(shape: &Shape, o: [f32; 3], d: [f32; 3]) -> Option<f32> {
    const EPS: f32 = 1e-3;
    match *shape {
        Shape::Box { min, max } => {
            let mut t0 = f32::NEG_INFINITY;
            let mut t1 = f32::INFINITY;
            for a in 0..3 {
                let inv = 1.0 / d[a];
                let (mut ta, mut tb) = ((min[a] - o[a]) * inv, (max[a] - o[a]) * inv);
                if ta > tb {
                    std::mem::swap(&mut ta, &mut tb);
                }
                t0 = t0.max(ta);
                t1 = t1.min(tb);
            }
            (t0 <= t1 && t0 > EPS).then_some(t0)
        }
        Shape::Cylinder { c, r, z0, z1 } => {
            let (ox, oy) = (o[0] - c[0], o[1] - c[1]);
            let a = d[0] * d[0] + d[1] * d[1];
            let b = 2.0 * (d[0] * ox + d[1] * oy);
            let cc = ox * ox + oy * oy - r * r;
            let disc = b * b - 4.0 * a * cc;
            if disc < 0.0 || a == 0.0 {
                return None;
            }
            let t = (-b - disc.sqrt()) / (2.0 * a);
            let z = o[2] + t * d[2];
            (t > EPS && z >= z0 && z <= z1).then_some(t)
        }
        Shape::Sphere { c, r } => {
            let oc = [o[0] - c[0], o[1] - c[1], o[2] - c[2]];
            let b = oc[0] * d[0] + oc[1] * d[1] + oc[2] * d[2];
            let cc = oc[0] * oc[0] + oc[1] * oc[1] + oc[2] * oc[2] - r * r;
            let disc = b * b - cc;
            if disc < 0.0 {
                return None;
            }
            let t = -b - disc.sqrt();
            (t > EPS).then_some(t)
        }
    }
}

/// Casts one full revolution from world position (`ego_x`, EGO_Y) at time `t` (seconds).
pub fn scan(sensor: &Sensor, scene: &Scene, ego_x: f32, t: f32, rng: &mut Rng) -> Vec<Hit> {
    let w = sensor.columns;
    // objects in the sensor frame at time t, binned by the azimuth columns they can cover
    let objs: Vec<Object> = scene
        .objects
        .iter()
        .filter_map(|ob| {
            let shape = ob.shape.shifted(ob.speed * t - ego_x, -EGO_Y);
            let (c, r) = shape.footprint();
            (c[0].hypot(c[1]) - r < sensor.max_range).then_some(Object { shape, ..*ob })
        })
        .collect();
    let col_width = std::f32::consts::TAU / w as f32;
    let mut bins: Vec<Vec<u32>> = vec![Vec::new(); w];
    for (i, ob) in objs.iter().enumerate() {
        let (c, r) = ob.shape.footprint();
        let dist = c[0].hypot(c[1]);
        if dist <= r + 0.05 {
            bins.iter_mut().for_each(|b| b.push(i as u32));
            continue;
        }
        let az = c[1].atan2(c[0]);
        let half = (r / dist).min(1.0).asin() + col_width;
        let lo = ((std::f32::consts::PI - (az + half)) / col_width - 0.5).floor() as i64;
        let hi = ((std::f32::consts::PI - (az - half)) / col_width - 0.5).ceil() as i64;
        for col in lo..=hi {
            bins[col.rem_euclid(w as i64) as usize].push(i as u32);
        }
    }
    let offset = rng.range(0.0, 1.0) as f32;
    let mut hits = Vec::with_capacity(sensor.elevations.len() * w);
    let nb = sensor.elevations.len();
    for (b, &el) in sensor.elevations.iter().enumerate() {
        // a real sensor's beams sit slightly off their nominal angles, fixed per beam
        let el = el + 0.08 * ((b as f32 * 2.399).sin());
        for (col, bin) in bins.iter().enumerate() {
            let jitter = 0.004 * rng.normal() as f32;
            let (se, ce) = (el + jitter).to_radians().sin_cos();
            let yaw = std::f32::consts::PI - (col as f32 + offset) * col_width;
            let (sy, cy) = yaw.sin_cos();
            let d = [ce * cy, ce * sy, se];
            let o = [0.0, 0.0, sensor.height];
            let mut best = f32::INFINITY;
            let mut what = None;
            if d[2] < 0.0 {
                best = -sensor.height / d[2];
            }
            for &i in bin {
                let ob = &objs[i as usize];
                if let Some(tt) = intersect(&ob.shape, o, d) {
                    if tt < best {
                        best = tt;
                        what = Some(ob);
                    }
                }
            }
            let ring = match sensor.ring_order {
                RingOrder::BottomFirst => (nb - 1 - b) as u16,
                RingOrder::TopFirst => b as u16,
            };
            if best > sensor.max_range || rng.chance(sensor.drop_rate * (1.0 + best as f64 / 40.0))
            {
                if sensor.origin_returns {
                    hits.push(Hit {
                        p: [0.0; 3],
                        remission: 0.0,
                        material: Material::Road,
                        instance: 0,
                        ring,
                        returned: false,
                    });
                }
                continue;
            }
            let (material, instance) = match what {
                Some(ob) => (ob.material, ob.instance),
                None => (ground_material(best * d[1] + EGO_Y), 0),
            };
            let range = best + sensor.range_noise * rng.normal() as f32;
            let rem = material.remission() + 0.06 * rng.normal() as f32 - 0.0015 * best;
            hits.push(Hit {
                p: [range * d[0], range * d[1], range * d[2]],
                remission: rem.clamp(0.0, 0.99),
                material,
                instance,
                ring,
                returned: true,
            });
        }
    }
    hits
}
