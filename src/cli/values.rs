//! The values of the command line's options, parsed and checked by clap before any dataset is
//! opened: `FromStr` types for sizes, angles, grids and shards, and the CLI's mirrors of the
//! library's enums (the library does not depend on clap).

use lasermix::core::kind::Kind;
use lasermix::geometry::range_image::Rows;
use lasermix::mix::Strategy;
use lasermix::split::files::Format;
use std::str::FromStr;

/// The largest range image side and voxel grid axis accepted (the library's limit).
pub use lasermix::core::limits::MAX_SIDE;

/// The most worker threads `--jobs` accepts (0 = one per core).
pub const MAX_JOBS: u64 = lasermix::core::limits::MAX_THREADS;

/// Numbers separated by `,` (or `x` for sizes); `pi` and `-pi` stand for ±π.
fn numbers(s: &str, n: usize, what: &str) -> Result<Vec<f64>, String> {
    let v: Vec<f64> = s
        .split([',', 'x', 'X'])
        .map(|t| match t.trim() {
            "pi" => Ok(std::f64::consts::PI),
            "-pi" => Ok(-std::f64::consts::PI),
            t => t.parse::<f64>(),
        })
        .collect::<Result<_, _>>()
        .map_err(|_| format!("expected {what}: {n} numbers"))?;
    if v.len() != n {
        return Err(format!("expected {what}: {n} numbers, got {}", v.len()));
    }
    if v.iter().any(|x| !x.is_finite()) {
        return Err(format!("expected {what}: every number must be finite"));
    }
    Ok(v)
}

/// Whole numbers separated by `,` or `x`, each in `min..=max`.
fn counts(s: &str, n: usize, what: &str, min: usize, max: usize) -> Result<Vec<usize>, String> {
    let v: Vec<usize> = s
        .split([',', 'x', 'X'])
        .map(|t| t.trim().parse::<usize>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("expected {what}: {n} whole numbers"))?;
    if v.len() != n {
        return Err(format!(
            "expected {what}: {n} whole numbers, got {}",
            v.len()
        ));
    }
    if v.iter().any(|x| !(min..=max).contains(x)) {
        return Err(format!("expected {what}: every number from {min} to {max}"));
    }
    Ok(v)
}

/// `--range HxW`: a range image size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RangeSize {
    pub height: usize,
    pub width: usize,
}

impl FromStr for RangeSize {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let v = counts(s, 2, "HxW", 1, MAX_SIDE)?;
        Ok(RangeSize {
            height: v[0],
            width: v[1],
        })
    }
}

/// `--max-scan-bytes`: a byte count, plain or with a binary suffix `K`, `M`, `G`, `T` (KiB…TiB),
/// whole or a fraction of the unit (`1.5G`, rounded down to bytes).
pub fn byte_size(s: &str) -> Result<u64, String> {
    let t = s.trim();
    let (num, shift) = match t.char_indices().last() {
        Some((i, c)) if c.is_ascii_alphabetic() => {
            let shift = match c.to_ascii_uppercase() {
                'K' => 10,
                'M' => 20,
                'G' => 30,
                'T' => 40,
                _ => {
                    return Err(format!(
                        "{s:?}: expected bytes, or a number with K, M, G or T"
                    ))
                }
            };
            (&t[..i], shift)
        }
        _ => (t, 0),
    };
    let whole = num
        .parse::<u64>()
        .ok()
        .and_then(|v| v.checked_mul(1 << shift));
    // a fraction of a unit (`1.5G`), rounded down to whole bytes
    let fraction = || {
        let v = num
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite() && shift > 0)?;
        let bytes = (v * (1u64 << shift) as f64).floor();
        (bytes >= 1.0 && bytes < u64::MAX as f64).then_some(bytes as u64)
    };
    whole.or_else(fraction).filter(|&v| v > 0).ok_or_else(|| {
        format!("{s:?}: expected a positive byte count such as 1073741824, 1G or 1.5G")
    })
}

pub use lasermix::core::limits::RANGE_BYTES_PER_PIXEL;

/// Refuses a range image of `height`×`width` whose per-scan bytes exceed `budget`
/// ([`lasermix::core::limits::check_range`]), naming the option and the limit.
pub fn check_range_budget(height: usize, width: usize, budget: u64) -> Result<(), String> {
    lasermix::core::limits::check_range(height, width, budget).map_err(|e| match e {
        lasermix::core::limits::RangeLimit::Bytes { bytes, .. } => format!(
            "--range {height}x{width} needs {bytes} bytes per scan ({RANGE_BYTES_PER_PIXEL} bytes \
             per pixel), over the budget of {budget} bytes; give a smaller --range or raise \
             --max-scan-bytes"
        ),
        e => format!("--range: {e}"),
    })
}

/// `--fov UP,DOWN`: a vertical field of view in degrees, −90 ≤ DOWN < UP ≤ 90.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fov {
    pub up: f64,
    pub down: f64,
}

impl FromStr for Fov {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let v = numbers(s, 2, "UP,DOWN in degrees")?;
        if !lasermix::geometry::range_image::valid_fov(v[0], v[1]) {
            let hint = if v[0] < v[1] {
                format!(" (UP comes first: {},{})", v[1], v[0])
            } else {
                String::new()
            };
            return Err(format!(
                "expected UP,DOWN in degrees with -90 <= DOWN < UP <= 90{hint}"
            ));
        }
        Ok(Fov {
            up: v[0],
            down: v[1],
        })
    }
}

/// `--voxel R,A,Z`: a voxel grid, at least 2 cells on every axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid(pub [usize; 3]);

impl FromStr for Grid {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let v = counts(s, 3, "R,A,Z", 2, MAX_SIDE)?;
        Ok(Grid([v[0], v[1], v[2]]))
    }
}

/// `--voxel-bounds RMIN,RMAX,AMIN,AMAX,ZMIN,ZMAX`: finite bounds, every MIN below its MAX.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VoxelBounds {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl FromStr for VoxelBounds {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let v = numbers(s, 6, "RMIN,RMAX,AMIN,AMAX,ZMIN,ZMAX")?;
        let b = VoxelBounds {
            min: [v[0], v[2], v[4]],
            max: [v[1], v[3], v[5]],
        };
        if (0..3).any(|i| b.min[i] >= b.max[i]) {
            return Err("every MIN must be below its MAX".into());
        }
        Ok(b)
    }
}

/// `--shard I/N` or `--shard auto` (I and N from a Slurm job array's or a Kubernetes Indexed Job's
/// environment, read when the argument is parsed).
pub fn shard(s: &str) -> Result<lasermix::output::shard::Shard, String> {
    use lasermix::output::shard::{Shard, ShardError};
    Shard::parse(s, |k| std::env::var(k).ok()).map_err(|e| match e {
        ShardError::Auto(why) => format!("--shard auto: {why}; give --shard I/N"),
        other => other.to_string(),
    })
}

/// `--pitch UP,DOWN`: an inclination range in degrees, −90 < DOWN < UP < 90, in the order of
/// `--fov`. The old order DOWN,UP (given before both options took UP,DOWN) is unambiguous, since
/// UP > DOWN: it is still read, with a deprecation warning on stderr.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pitch {
    pub up: f64,
    pub down: f64,
}

impl Pitch {
    /// The value and whether it was given in the old order DOWN,UP.
    fn parse(s: &str) -> Result<(Pitch, bool), String> {
        let bad = || "expected UP,DOWN in degrees with -90 < DOWN < UP < 90".to_string();
        let v = numbers(s, 2, "UP,DOWN in degrees")?;
        let (up, down, old) = if v[0] < v[1] {
            (v[1], v[0], true)
        } else {
            (v[0], v[1], false)
        };
        // NaN and infinities were refused by `numbers`; equal values give no range
        if lasermix::geometry::areas::PitchRange::new(up, down).is_none() {
            return Err(bad());
        }
        Ok((Pitch { up, down }, old))
    }
}

impl FromStr for Pitch {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (p, old) = Pitch::parse(s)?;
        if old {
            super::warning(&format!(
                "--pitch {s}: DOWN,UP is the old order and is deprecated; write UP,DOWN as --fov \
                 does: --pitch {},{}",
                p.up, p.down
            ));
        }
        Ok(p)
    }
}

/// `--seed`: a whole number from 0 to 2^64 − 1 (a negative one is named as such, not as
/// "invalid digit").
pub fn seed_value(s: &str) -> Result<u64, String> {
    s.trim()
        .parse::<u64>()
        .map_err(|_| format!("a seed is a whole number from 0 to {}", u64::MAX))
}

/// A probability: a finite number from 0 to 1 (both included), as a clap value parser.
pub fn probability(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && (0.0..=1.0).contains(&v) => Ok(v),
        Ok(v) => Err(format!(
            "{v} is not a probability: give a number from 0 to 1"
        )),
        Err(e) => Err(format!("{e}: give a number from 0 to 1")),
    }
}

/// A whole number in `range`, as a clap value parser for `usize` options.
pub fn count(range: impl std::ops::RangeBounds<u64>) -> Count {
    use std::ops::Bound;
    let lo = match range.start_bound() {
        Bound::Included(&v) => v,
        Bound::Excluded(&v) => v + 1,
        Bound::Unbounded => 0,
    };
    let hi = match range.end_bound() {
        Bound::Included(&v) => v,
        Bound::Excluded(&v) => v - 1,
        Bound::Unbounded => usize::MAX as u64,
    };
    Count { lo, hi, note: "" }
}

/// `--jobs`: worker threads, 0 (one per core) to [`MAX_JOBS`].
pub fn jobs() -> Count {
    Count {
        note: " (0: one thread per core)",
        ..count(0..=MAX_JOBS)
    }
}

/// The parser of [`count`]: anything but a whole number in `lo..=hi` (a negative number
/// included, which the command line hands over as a value) is refused saying what the option
/// takes (`--jobs takes a whole number from 0 to 1024`), not as clap's tip to pass it after `--`.
#[derive(Clone, Copy, Debug)]
pub struct Count {
    lo: u64,
    hi: u64,
    note: &'static str,
}

impl clap::builder::TypedValueParser for Count {
    type Value = usize;
    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &std::ffi::OsStr,
    ) -> Result<usize, clap::Error> {
        let text = value.to_string_lossy();
        match text.trim().parse::<u64>() {
            Ok(v) if (self.lo..=self.hi).contains(&v) => Ok(v as usize),
            _ => {
                let name = arg
                    .and_then(|a| a.get_long())
                    .map_or("the option".to_string(), |l| format!("--{l}"));
                let shown = arg.map_or(name.clone(), |a| a.to_string());
                let takes = if self.hi == usize::MAX as u64 {
                    format!("{} or more", self.lo)
                } else {
                    format!("a whole number from {} to {}", self.lo, self.hi)
                };
                let mut e = clap::Error::raw(
                    clap::error::ErrorKind::ValueValidation,
                    format!(
                        "invalid value '{text}' for '{shown}': {name} takes {takes}{}\n",
                        self.note
                    ),
                );
                if !cmd.get_name().is_empty() {
                    e = e.with_cmd(cmd);
                }
                Err(e)
            }
        }
    }
}

/// `--dataset`: the kinds of dataset lasermix reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum KindArg {
    #[value(name = "semantickitti")]
    SemanticKitti,
    #[value(name = "scribblekitti")]
    ScribbleKitti,
    #[value(name = "nuscenes")]
    NuScenes,
    #[value(name = "mcap")]
    Mcap,
}

impl From<KindArg> for Kind {
    fn from(k: KindArg) -> Kind {
        match k {
            KindArg::SemanticKitti => Kind::SemanticKitti,
            KindArg::ScribbleKitti => Kind::ScribbleKitti,
            KindArg::NuScenes => Kind::NuScenes,
            KindArg::Mcap => Kind::Mcap,
        }
    }
}

/// `synth --dataset`: the layouts synth writes (not MCAP).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum LayoutArg {
    #[value(name = "semantickitti")]
    SemanticKitti,
    #[value(name = "scribblekitti")]
    ScribbleKitti,
    #[value(name = "nuscenes")]
    NuScenes,
    /// MCAP recordings of a sensor preset (`--sensor`), one per sequence
    #[value(name = "mcap")]
    Mcap,
}

impl From<LayoutArg> for Kind {
    fn from(k: LayoutArg) -> Kind {
        match k {
            LayoutArg::SemanticKitti => Kind::SemanticKitti,
            LayoutArg::ScribbleKitti => Kind::ScribbleKitti,
            LayoutArg::NuScenes => Kind::NuScenes,
            LayoutArg::Mcap => Kind::Mcap,
        }
    }
}

/// `convert --rows`: how rows are chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum RowsArg {
    /// from the inclination and the vertical FOV (semantic-kitti-api)
    Inclination,
    /// from the ring column in the sensor's ring order: row = H − 1 − ring where ring 0 is the
    /// bottom beam (Velodyne, nuScenes), row = ring where it is the top one (Ouster, Hesai)
    Ring,
}

impl From<RowsArg> for Rows {
    fn from(r: RowsArg) -> Rows {
        match r {
            RowsArg::Inclination => Rows::Inclination,
            RowsArg::Ring => Rows::Ring,
        }
    }
}

/// `split --format`: the format of written lists.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum FormatArg {
    /// one lasermix scan id per line
    Ids,
    /// LaserMix's lists: KITTI velodyne paths, nuScenes sample tokens
    Lasermix,
    /// mmdet3d info pickles (what the current LaserMix code loads)
    Mmdet3d,
}

impl From<FormatArg> for Format {
    fn from(f: FormatArg) -> Format {
        match f {
            FormatArg::Ids => Format::Ids,
            FormatArg::Lasermix => Format::Lasermix,
            FormatArg::Mmdet3d => Format::Mmdet3d,
        }
    }
}

/// `mix --strategy`: how the two scans of a pair are mixed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum StrategyArg {
    /// alternating inclination areas of A and B
    Lasermix,
    /// azimuth × inclination cells, alternating like a checkerboard
    LasermixGrid,
    /// a random range-view box of B pasted into A
    Cutmix,
    /// that box emptied in A
    Cutout,
    /// every point to output 1 or 2 with p = 0.5
    Mixup,
    /// the union of both scans
    Mix3d,
    /// an azimuth sector swap plus rotate-pasted instances
    Polarmix,
}

impl From<StrategyArg> for Strategy {
    fn from(s: StrategyArg) -> Strategy {
        match s {
            StrategyArg::Lasermix => Strategy::Lasermix,
            StrategyArg::LasermixGrid => Strategy::LasermixGrid,
            StrategyArg::Cutmix => Strategy::Cutmix,
            StrategyArg::Cutout => Strategy::Cutout,
            StrategyArg::Mixup => Strategy::Mixup,
            StrategyArg::Mix3d => Strategy::Mix3d,
            StrategyArg::Polarmix => Strategy::Polarmix,
        }
    }
}

/// `--sensor`: a preset of [`lasermix::input::presets::SENSORS`] by name, or `auto`.
pub fn sensor_choice(
) -> impl clap::builder::TypedValueParser<Value = lasermix::input::sensor::Choice> {
    |s: &str| lasermix::input::sensor::choice(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::ValueEnum;

    #[test]
    fn byte_counts_take_whole_and_fractional_units() {
        assert_eq!(byte_size("1073741824"), Ok(1 << 30));
        assert_eq!(byte_size("1G"), Ok(1 << 30));
        assert_eq!(byte_size("1.5G"), Ok(3 << 29));
        assert_eq!(byte_size("0.5k"), Ok(512));
        for bad in [
            "0", "0.1", "1.5", "0.0001K", "-1G", "NaNG", "infG", "1X", "", "G",
        ] {
            assert!(byte_size(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn values_parse_and_refuse() {
        assert_eq!(
            "64x2048".parse::<RangeSize>(),
            Ok(RangeSize {
                height: 64,
                width: 2048
            })
        );
        for bad in ["64.5x2048", "0x2048", "64", "64x2048x3", "x", "99999999x2"] {
            assert!(bad.parse::<RangeSize>().is_err(), "{bad}");
        }
        assert_eq!(
            "3,-25".parse::<Fov>(),
            Ok(Fov {
                up: 3.0,
                down: -25.0
            })
        );
        for bad in ["nan,3", "3,nan", "-25,3", "inf,-3", "3", "95,0"] {
            assert!(bad.parse::<Fov>().is_err(), "{bad}");
        }
        assert_eq!("480,360,32".parse::<Grid>(), Ok(Grid([480, 360, 32])));
        assert!("1,360,32".parse::<Grid>().is_err() && "2.5,3,3".parse::<Grid>().is_err());
        let b: VoxelBounds = "0,50,-pi,pi,-4,2".parse().unwrap();
        assert_eq!(b.min, [0.0, -std::f64::consts::PI, -4.0]);
        for bad in ["0,50,nan,3.14,-4,2", "0,50,1,1,-4,2", "0,50,-pi,pi,-4"] {
            assert!(bad.parse::<VoxelBounds>().is_err(), "{bad}");
        }
        let p = Pitch {
            up: 3.0,
            down: -25.0,
        };
        assert_eq!(Pitch::parse("3,-25"), Ok((p, false)));
        assert_eq!(
            Pitch::parse("-25,3"),
            Ok((p, true)),
            "the old order, deprecated"
        );
        for bad in [
            "nan,3", "3,3", "3,-90", "-90,3", "-25,nan", "inf,-25", "3", "3,-25,1",
        ] {
            assert!(Pitch::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn mirrors_name_the_library_values() {
        for k in KindArg::value_variants() {
            let name = k.to_possible_value().unwrap().get_name().to_string();
            assert_eq!(Kind::from(*k).name(), name);
        }
        for s in StrategyArg::value_variants() {
            let name = s.to_possible_value().unwrap().get_name().to_string();
            assert_eq!(Strategy::from(*s).name(), name);
        }
        for f in FormatArg::value_variants() {
            let name = f.to_possible_value().unwrap().get_name().to_string();
            let serde = serde_json::to_value(Format::from(*f)).unwrap();
            assert_eq!(serde, name);
        }
        for r in RowsArg::value_variants() {
            let name = r.to_possible_value().unwrap().get_name().to_string();
            assert_eq!(serde_json::to_value(Rows::from(*r)).unwrap(), name);
        }
    }
}
