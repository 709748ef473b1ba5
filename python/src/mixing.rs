//! LaserMix and its baselines on scans given as numpy arrays: the library's picks
//! (`lasermix::mix`) decide which point of A or B each output point is, and every column of the
//! points (x, y, z, intensity and any other) and the labels, of whatever integer type, follow
//! them. A `seed` draws as `lasermix mix --seed` draws for pair `pair`, so the outputs are those
//! `mix` writes; `seed=None` draws a fresh seed.

use crate::arrays::{numpy, opt, scan_of, vec1, vec2, Ints, Unsigned};
use crate::errors::invalid;
use ::lasermix::core::rng::{Rng, Stream};
use ::lasermix::mix::{baselines, lasermix as lm, polarmix, Picks};
use ::lasermix::{PitchRange, Scan};
use numpy::{PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyTuple;

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(py_lasermix, m)?)?;
    m.add_function(wrap_pyfunction!(py_polarmix, m)?)?;
    m.add_function(wrap_pyfunction!(py_polarmix_one, m)?)?;
    m.add_function(wrap_pyfunction!(py_cutmix, m)?)?;
    m.add_function(wrap_pyfunction!(py_cutout, m)?)?;
    m.add_function(wrap_pyfunction!(py_mixup, m)?)?;
    m.add_function(wrap_pyfunction!(py_mix3d, m)?)?;
    Ok(())
}

/// One scan of a pair: its points and their labels (None: unlabeled).
struct Side<'py> {
    points: PyReadonlyArray2<'py, f32>,
    labels: Option<Ints<'py>>,
}

impl<'py> Side<'py> {
    fn of(
        points: &Bound<'py, PyAny>,
        labels: Option<&Bound<'py, PyAny>>,
        name: &str,
    ) -> PyResult<Self> {
        let pts = crate::arrays::points(points, &format!("points_{name}"))?;
        let n = pts.shape()[0];
        let labels = labels
            .filter(|l| !l.is_none())
            .map(|l| Ints::of(l, Some(n), &format!("labels_{name}")))
            .transpose()?;
        Ok(Side {
            points: pts,
            labels,
        })
    }
    fn len(&self) -> usize {
        self.points.shape()[0]
    }
    fn width(&self) -> usize {
        self.points.shape()[1]
    }
    /// The library's scan of the points (labels left out: only PolarMix reads them).
    fn scan(&self, name: &str) -> PyResult<Scan> {
        scan_of(
            self.points.as_slice()?,
            self.width(),
            &format!("points_{name}"),
        )
    }
    /// [`Side::scan`] with the labels, as u32 (values that do not fit match no class).
    fn labeled_scan(&self, name: &str) -> PyResult<Scan> {
        let mut s = self.scan(name)?;
        if let Some(l) = &self.labels {
            s.labels = Some(l.to_u32_saturating()?);
        }
        Ok(s)
    }
}

/// A and B of a pair: the same number of columns, and labels of one dtype on both sides (a side
/// without labels gets zeros of the other's dtype).
fn pair<'py>(
    points_a: &Bound<'py, PyAny>,
    labels_a: Option<&Bound<'py, PyAny>>,
    points_b: &Bound<'py, PyAny>,
    labels_b: Option<&Bound<'py, PyAny>>,
) -> PyResult<(Side<'py>, Side<'py>)> {
    let mut a = Side::of(points_a, labels_a, "a")?;
    let mut b = Side::of(points_b, labels_b, "b")?;
    if a.width() != b.width() {
        return Err(invalid(format!(
            "points_a has {} columns and points_b {}: the outputs take their rows from both",
            a.width(),
            b.width()
        )));
    }
    let np = numpy(points_a.py())?;
    // a side without labels: zeros (ignore) of the other side's dtype
    let zeros = |other: &Ints<'py>, n: usize, what: &str| -> PyResult<Ints<'py>> {
        let dtype = other.object().getattr("dtype")?;
        Ints::of(&np.call_method1("zeros", (n, dtype))?, Some(n), what)
    };
    match (&a.labels, &b.labels) {
        (Some(la), Some(lb)) => {
            let (ta, tb) = (la.object().getattr("dtype")?, lb.object().getattr("dtype")?);
            if !ta.eq(&tb)? {
                // both in the integer dtype that holds every value of either (numpy's
                // result_type), never one cast into the other's range
                let common = np.call_method1("result_type", (&ta, &tb))?;
                let kind: String = common.getattr("kind")?.extract()?;
                if kind != "i" && kind != "u" {
                    return Err(invalid(format!(
                        "labels_a ({ta}) and labels_b ({tb}): no integer dtype holds the values of both"
                    )));
                }
                let cast = |l: &Ints<'py>, n: usize, what: &str| -> PyResult<Ints<'py>> {
                    let arr = np.call_method1("ascontiguousarray", (l.object(), &common))?;
                    Ints::of(&arr, Some(n), what)
                };
                let (ca, cb) = (
                    cast(la, a.len(), "labels_a")?,
                    cast(lb, b.len(), "labels_b")?,
                );
                a.labels = Some(ca);
                b.labels = Some(cb);
            }
        }
        (Some(la), None) => b.labels = Some(zeros(la, b.len(), "labels_b")?),
        (None, Some(lb)) => a.labels = Some(zeros(lb, a.len(), "labels_a")?),
        (None, None) => {}
    }
    Ok((a, b))
}

/// The labels of an output: A's and B's gathered by its picks, in their dtype.
fn gather_labels<'py>(
    py: Python<'py>,
    picks: &Picks,
    a: &Ints<'py>,
    b: &Ints<'py>,
) -> PyResult<Bound<'py, PyAny>> {
    macro_rules! arms {
        ($($v:ident),*) => {
            match (a, b) {
                $((Ints::$v(x), Ints::$v(y)) => {
                    let (x, y) = (x.as_slice()?, y.as_slice()?);
                    let out = py.detach(|| picks.gather_rows(x, y, 1));
                    Ok(vec1(py, out).into_any())
                })*
                _ => Err(invalid("labels_a and labels_b of different dtypes")),
            }
        };
    }
    arms!(U8, U16, U32, U64, I8, I16, I32, I64)
}

/// An output's rows: A's and B's rows gathered by its picks, every column kept; with `xyz`
/// (PolarMix's rotated copies) the coordinates are that scan's.
fn rows_of(picks: &Picks, ra: &[f32], rb: &[f32], c: usize, xyz: Option<&Scan>) -> Vec<f32> {
    let mut rows = picks.gather_rows(ra, rb, c);
    if let Some(s) = xyz {
        for (j, r) in rows.chunks_exact_mut(c).enumerate() {
            r[0] = s.x[j];
            r[1] = s.y[j];
            r[2] = s.z[j];
        }
    }
    rows
}

/// One output as (points, labels), its rows made.
fn output<'py>(
    py: Python<'py>,
    rows: Vec<f32>,
    picks: &Picks,
    a: &Side<'py>,
    b: &Side<'py>,
) -> PyResult<Bound<'py, PyTuple>> {
    let labels = match (&a.labels, &b.labels) {
        (Some(la), Some(lb)) => gather_labels(py, picks, la, lb)?,
        _ => py.None().into_bound(py),
    };
    PyTuple::new(py, [vec2(py, rows, a.width()).into_any(), labels])
}

/// Both outputs, their rows gathered side by side on the pool when they are large.
fn outputs<'py>(
    py: Python<'py>,
    (one, two): (Picks, Picks),
    a: &Side<'py>,
    b: &Side<'py>,
    xyz: Option<(&Scan, &Scan)>,
) -> PyResult<Bound<'py, PyTuple>> {
    let (ra, rb, c) = (a.points.as_slice()?, b.points.as_slice()?, a.width());
    let (x1, x2) = (xyz.map(|x| x.0), xyz.map(|x| x.1));
    let (r1, r2) = py.detach(|| {
        if (one.len() + two.len()) * c < 1 << 18 {
            (rows_of(&one, ra, rb, c, x1), rows_of(&two, ra, rb, c, x2))
        } else {
            crate::pool::install(|| {
                rayon::join(
                    || rows_of(&one, ra, rb, c, x1),
                    || rows_of(&two, ra, rb, c, x2),
                )
            })
        }
    });
    PyTuple::new(
        py,
        [output(py, r1, &one, a, b)?, output(py, r2, &two, a, b)?],
    )
}

/// The library's scans of A and B, made without the GIL (side by side when large).
fn scans(py: Python<'_>, a: &Side<'_>, b: &Side<'_>) -> PyResult<(Scan, Scan)> {
    let (ra, rb) = (a.points.as_slice()?, b.points.as_slice()?);
    let (wa, wb) = (a.width(), b.width());
    py.detach(|| crate::arrays::scans_of((ra, wa), (rb, wb)))
}

/// A seed no other call draws: the process's id, the clock and a count of the calls, hashed with
/// a random key. The key alone is not enough: its per-thread state is copied by `fork`, so every
/// DataLoader worker forked from one parent drew the same "fresh" seeds (trial of 2026-12-24).
fn fresh_seed() -> u64 {
    use std::hash::{BuildHasher, Hasher};
    use std::sync::atomic::{AtomicU64, Ordering};
    static CALLS: AtomicU64 = AtomicU64::new(0);
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u32(std::process::id());
    h.write_u64(CALLS.fetch_add(1, Ordering::Relaxed));
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    h.write_u128(now);
    h.finish()
}

/// The generator of pair `pair` under `seed` (`mix`'s), or of a fresh seed.
pub fn rng(seed: Option<Unsigned<u64>>, pair: Unsigned<u64>) -> Rng {
    let (seed, pair) = (opt(seed), pair.0);
    let seed = seed.unwrap_or_else(fresh_seed);
    Rng::derive(seed, Stream::MixPair, pair)
}

/// `areas`: an int fixes the number of areas, a sequence is drawn from.
pub fn areas_arg(areas: &Bound<'_, PyAny>) -> PyResult<(Option<usize>, Vec<usize>)> {
    let (fixed, list) = match areas.extract::<usize>() {
        Ok(n) => (Some(n), vec![n]),
        Err(_) => {
            let list: Vec<usize> = areas.extract().map_err(|_| {
                invalid("areas: a number of areas (an int), or a sequence of them to draw from")
            })?;
            (None, list)
        }
    };
    let max = lasermix::mix::MAX_AREAS;
    if list.is_empty() || list.iter().any(|&n| !(1..=max).contains(&n)) {
        return Err(invalid(format!(
            "areas={list:?}: each number of areas is 1 to {max}, as mix --areas takes, and at least one is given"
        )));
    }
    Ok((fixed, list))
}

fn pitch_arg((up, down): (f64, f64)) -> PyResult<PitchRange> {
    PitchRange::new(up, down).ok_or_else(|| {
        invalid(format!(
            "pitch=({up}, {down}): (up, down) in degrees, with -90 < down < up < 90"
        ))
    })
}

/// LaserMix of A and B: output 1 takes the even inclination areas (0 at the top) from A and the
/// odd ones from B, output 2 the rest; points keep their order inside an area.
#[pyfunction]
#[pyo3(name = "lasermix")]
#[pyo3(signature = (points_a, labels_a, points_b, labels_b, *, areas=None, pitch=(3.0, -25.0), seed=None, pair=Unsigned(0)))]
#[allow(clippy::too_many_arguments)]
fn py_lasermix<'py>(
    py: Python<'py>,
    points_a: &Bound<'py, PyAny>,
    labels_a: Option<&Bound<'py, PyAny>>,
    points_b: &Bound<'py, PyAny>,
    labels_b: Option<&Bound<'py, PyAny>>,
    areas: Option<&Bound<'py, PyAny>>,
    pitch: (f64, f64),
    seed: Option<Unsigned<u64>>,
    pair: Unsigned<u64>,
) -> PyResult<Bound<'py, PyTuple>> {
    let (fixed, list) = match areas {
        Some(a) => areas_arg(a)?,
        None => (None, vec![3, 4, 5, 6]),
    };
    let pitch = pitch_arg(pitch)?;
    let (a, b) = self::pair(points_a, labels_a, points_b, labels_b)?;
    let (sa, sb) = scans(py, &a, &b)?;
    let picks = py.detach(|| {
        let n = fixed.unwrap_or_else(|| ::lasermix::mix::draw_areas(&list, &mut rng(seed, pair)));
        lm::lasermix(&sa, &sb, n, pitch)
    });
    outputs(py, picks, &a, &b, None)
}

fn polar_params(
    instance_classes: Option<Vec<i64>>,
    swap_ratio: f64,
    rotate_paste_ratio: f64,
) -> PyResult<polarmix::PolarMixParams> {
    // the pasted classes are label values compared as class indices 0..=255 (a raw SemanticKITTI
    // label, with its instance in the high bits, is no class: map it with Dataset.classes)
    let instance_classes = instance_classes
        .map(|v| {
            v.iter()
                .map(|&c| {
                    u8::try_from(c).map_err(|_| {
                        invalid(format!(
                            "instance_classes: {c} is not a class index 0..255 (the labels are compared as class indices)"
                        ))
                    })
                })
                .collect::<PyResult<Vec<u8>>>()
        })
        .transpose()?;
    for (name, v) in [
        ("swap_ratio", swap_ratio),
        ("rotate_paste_ratio", rotate_paste_ratio),
    ] {
        if !(0.0..=1.0).contains(&v) {
            return Err(invalid(format!(
                "{name}={v}: a probability, from 0 to 1 (as --{} takes it)",
                name.replace('_', "-")
            )));
        }
    }
    Ok(polarmix::PolarMixParams {
        swap_ratio,
        rotate_paste_ratio,
        instance_classes: instance_classes.unwrap_or_else(|| {
            ::lasermix::input::presets::polarmix_classes(::lasermix::Kind::SemanticKitti)
        }),
    })
}

/// PolarMix of A and B as mmdet3d's transform computes it: output 1 is A mixed with B, output 2
/// B mixed with A, drawing after output 1.
#[pyfunction]
#[pyo3(name = "polarmix")]
#[pyo3(signature = (points_a, labels_a, points_b, labels_b, *, instance_classes=None, swap_ratio=0.5, rotate_paste_ratio=1.0, seed=None, pair=Unsigned(0)))]
#[allow(clippy::too_many_arguments)]
fn py_polarmix<'py>(
    py: Python<'py>,
    points_a: &Bound<'py, PyAny>,
    labels_a: Option<&Bound<'py, PyAny>>,
    points_b: &Bound<'py, PyAny>,
    labels_b: Option<&Bound<'py, PyAny>>,
    instance_classes: Option<Vec<i64>>,
    swap_ratio: f64,
    rotate_paste_ratio: f64,
    seed: Option<Unsigned<u64>>,
    pair: Unsigned<u64>,
) -> PyResult<Bound<'py, PyTuple>> {
    let params = polar_params(instance_classes, swap_ratio, rotate_paste_ratio)?;
    let (a, b) = self::pair(points_a, labels_a, points_b, labels_b)?;
    let (sa, sb) = (a.labeled_scan("a")?, b.labeled_scan("b")?);
    let class_of = |l: u32| u8::try_from(l).ok();
    let ((s1, p1, _), (s2, p2, _)) = py.detach(|| {
        let mut rng = rng(seed, pair);
        let one = polarmix::polarmix_one(&sa, &sb, &params, &class_of, &mut rng, true);
        let two = polarmix::polarmix_one(&sb, &sa, &params, &class_of, &mut rng, false);
        (one, two)
    });
    outputs(py, (p1, p2), &a, &b, Some((&s1, &s2)))
}

/// One PolarMix output, `points` (mmdet3d's input) mixed with `mix_points`, its uniform draws
/// taken from `random()` in mmdet3d's order: the mmdet3d transform's core.
#[pyfunction]
#[pyo3(name = "polarmix_one")]
#[pyo3(signature = (points, labels, mix_points, mix_labels, *, instance_classes, swap_ratio=0.5, rotate_paste_ratio=1.0, random))]
#[allow(clippy::too_many_arguments)]
fn py_polarmix_one<'py>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    labels: Option<&Bound<'py, PyAny>>,
    mix_points: &Bound<'py, PyAny>,
    mix_labels: Option<&Bound<'py, PyAny>>,
    instance_classes: Vec<i64>,
    swap_ratio: f64,
    rotate_paste_ratio: f64,
    random: Py<PyAny>,
) -> PyResult<Bound<'py, PyTuple>> {
    let params = polar_params(Some(instance_classes), swap_ratio, rotate_paste_ratio)?;
    let (a, b) = self::pair(points, labels, mix_points, mix_labels)?;
    let (sa, sb) = (a.labeled_scan("a")?, b.labeled_scan("b")?);
    let class_of = |l: u32| u8::try_from(l).ok();
    let mut failed: Option<PyErr> = None;
    let (s, p, _) = py.detach(|| {
        let mut draw = || {
            Python::attach(
                |py| match random.call0(py).and_then(|v| v.extract::<f64>(py)) {
                    Ok(v) => v,
                    Err(e) => {
                        failed.get_or_insert(e);
                        0.0
                    }
                },
            )
        };
        polarmix::polarmix_drawn(&sa, &sb, &params, &class_of, &mut draw, true)
    });
    if let Some(e) = failed {
        return Err(e);
    }
    let (ra, rb, c) = (a.points.as_slice()?, b.points.as_slice()?, a.width());
    let rows = py.detach(|| rows_of(&p, ra, rb, c, Some(&s)));
    output(py, rows, &p, &a, &b)
}

/// CutMix: a random range-view box of B pasted into A (output 1), and of A into B (output 2).
/// The range view is `preset`'s unless given; rows by ring need `ring_a` and `ring_b`.
#[pyfunction]
#[pyo3(name = "cutmix")]
#[pyo3(signature = (points_a, labels_a, points_b, labels_b, *, height=None, width=None, fov=None, rows=None, ring_order=None, ring_a=None, ring_b=None, preset="semantickitti", seed=None, pair=Unsigned(0)))]
#[allow(clippy::too_many_arguments)]
fn py_cutmix<'py>(
    py: Python<'py>,
    points_a: &Bound<'py, PyAny>,
    labels_a: Option<&Bound<'py, PyAny>>,
    points_b: &Bound<'py, PyAny>,
    labels_b: Option<&Bound<'py, PyAny>>,
    height: Option<Unsigned<usize>>,
    width: Option<Unsigned<usize>>,
    fov: Option<(f64, f64)>,
    rows: Option<&str>,
    ring_order: Option<&str>,
    ring_a: Option<&Bound<'py, PyAny>>,
    ring_b: Option<&Bound<'py, PyAny>>,
    preset: &str,
    seed: Option<Unsigned<u64>>,
    pair: Unsigned<u64>,
) -> PyResult<Bound<'py, PyTuple>> {
    let image = BoxImage {
        height: opt(height),
        width: opt(width),
        fov,
        rows,
        ring_order,
        preset,
    };
    let scans = (points_a, labels_a, points_b, labels_b);
    boxed(py, scans, image, (ring_a, ring_b), seed, pair, true)
}

/// Cutout: the same random range-view box emptied in A (output 1) and in B (output 2).
/// The range view is `preset`'s unless given; rows by ring need `ring_a` and `ring_b`.
#[pyfunction]
#[pyo3(name = "cutout")]
#[pyo3(signature = (points_a, labels_a, points_b, labels_b, *, height=None, width=None, fov=None, rows=None, ring_order=None, ring_a=None, ring_b=None, preset="semantickitti", seed=None, pair=Unsigned(0)))]
#[allow(clippy::too_many_arguments)]
fn py_cutout<'py>(
    py: Python<'py>,
    points_a: &Bound<'py, PyAny>,
    labels_a: Option<&Bound<'py, PyAny>>,
    points_b: &Bound<'py, PyAny>,
    labels_b: Option<&Bound<'py, PyAny>>,
    height: Option<Unsigned<usize>>,
    width: Option<Unsigned<usize>>,
    fov: Option<(f64, f64)>,
    rows: Option<&str>,
    ring_order: Option<&str>,
    ring_a: Option<&Bound<'py, PyAny>>,
    ring_b: Option<&Bound<'py, PyAny>>,
    preset: &str,
    seed: Option<Unsigned<u64>>,
    pair: Unsigned<u64>,
) -> PyResult<Bound<'py, PyTuple>> {
    let image = BoxImage {
        height: opt(height),
        width: opt(width),
        fov,
        rows,
        ring_order,
        preset,
    };
    let scans = (points_a, labels_a, points_b, labels_b);
    boxed(py, scans, image, (ring_a, ring_b), seed, pair, false)
}

type Args<'a, 'py> = (
    &'a Bound<'py, PyAny>,
    Option<&'a Bound<'py, PyAny>>,
    &'a Bound<'py, PyAny>,
    Option<&'a Bound<'py, PyAny>>,
);

/// The range view of CutMix's and Cutout's box: a preset and what overrides it.
struct BoxImage<'a> {
    height: Option<usize>,
    width: Option<usize>,
    fov: Option<(f64, f64)>,
    rows: Option<&'a str>,
    ring_order: Option<&'a str>,
    preset: &'a str,
}

fn boxed<'py>(
    py: Python<'py>,
    (pa, la, pb, lb): Args<'_, 'py>,
    image: BoxImage<'_>,
    (ring_a, ring_b): (Option<&Bound<'py, PyAny>>, Option<&Bound<'py, PyAny>>),
    seed: Option<Unsigned<u64>>,
    pair: Unsigned<u64>,
    paste: bool,
) -> PyResult<Bound<'py, PyTuple>> {
    let spec = crate::project::range_spec(
        image.preset,
        image.height,
        image.width,
        image.fov,
        image.rows,
        image.ring_order,
    )?;
    let (a, b) = self::pair(pa, la, pb, lb)?;
    let ring_a = crate::project::ring_rows(&spec, ring_a, a.len(), "ring_a")?;
    let ring_b = crate::project::ring_rows(&spec, ring_b, b.len(), "ring_b")?;
    let (mut sa, mut sb) = scans(py, &a, &b)?;
    (sa.ring, sb.ring) = (ring_a, ring_b);
    let picks = py.detach(|| {
        let bx = baselines::random_box(&spec, &mut rng(seed, pair));
        if paste {
            baselines::cutmix(&sa, &sb, &spec, &bx)
        } else {
            baselines::cutout(&sa, &sb, &spec, &bx)
        }
    });
    outputs(py, picks, &a, &b, None)
}

/// Mixup as a random point partition: every point of A, then of B, goes to output 1 or 2 with
/// p = 0.5.
#[pyfunction]
#[pyo3(name = "mixup")]
#[pyo3(signature = (points_a, labels_a, points_b, labels_b, *, seed=None, pair=Unsigned(0)))]
fn py_mixup<'py>(
    py: Python<'py>,
    points_a: &Bound<'py, PyAny>,
    labels_a: Option<&Bound<'py, PyAny>>,
    points_b: &Bound<'py, PyAny>,
    labels_b: Option<&Bound<'py, PyAny>>,
    seed: Option<Unsigned<u64>>,
    pair: Unsigned<u64>,
) -> PyResult<Bound<'py, PyTuple>> {
    let (a, b) = self::pair(points_a, labels_a, points_b, labels_b)?;
    let (sa, sb) = scans(py, &a, &b)?;
    let picks = py.detach(|| baselines::mixup(&sa, &sb, &mut rng(seed, pair)));
    outputs(py, picks, &a, &b, None)
}

/// Mix3D: the union of A and B (both outputs; output 2 lists B first).
#[pyfunction]
#[pyo3(name = "mix3d")]
#[pyo3(signature = (points_a, labels_a, points_b, labels_b))]
fn py_mix3d<'py>(
    py: Python<'py>,
    points_a: &Bound<'py, PyAny>,
    labels_a: Option<&Bound<'py, PyAny>>,
    points_b: &Bound<'py, PyAny>,
    labels_b: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyTuple>> {
    let (a, b) = self::pair(points_a, labels_a, points_b, labels_b)?;
    let (sa, sb) = scans(py, &a, &b)?;
    let picks = py.detach(|| baselines::mix3d(&sa, &sb));
    outputs(py, picks, &a, &b, None)
}
