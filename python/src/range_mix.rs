//! `mix_range_images`: the range-view mixes of convert's cached images (`lasermix mix --cache`),
//! by the library's `mix::range::mix_images`: LaserMix by row bands, its grid, CutMix and Cutout.
//! Each output comes back as `mix --cache` writes its scan folder: the image, its labels, and
//! the point arrays of its filled pixels.

use crate::arrays::{numpy, vec1, vec2, Unsigned};
use crate::errors::{invalid, OrRaise};
use crate::mixing::{areas_arg, rng};
use lasermix::mix::range::{mix_images, CachedRange, PointArrays, RangeStrategy};
use numpy::{PyArray3, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(mix_range_images, m)?)?;
    Ok(())
}

/// A cached image from a dict with `range` (5 × H × W float32) and `range_label` (H × W uint8,
/// optional), as `Cache[i]` gives it.
fn image(d: &Bound<'_, PyAny>, name: &str) -> PyResult<CachedRange> {
    let np = numpy(d.py())?;
    let range = d.get_item("range").map_err(|_| {
        invalid(format!(
            "{name}: a dict with \"range\" (5 × H × W), as Cache[i]"
        ))
    })?;
    let range = np.call_method1("ascontiguousarray", (range, "float32"))?;
    let range = range
        .cast::<PyArray3<f32>>()
        .map_err(|_| invalid(format!("{name}[\"range\"]: expected 5 × H × W")))?;
    let shape = range.shape().to_vec();
    if shape[0] != 5 {
        return Err(invalid(format!(
            "{name}[\"range\"]: expected 5 × H × W (range, x, y, z, intensity), found {shape:?}"
        )));
    }
    let (height, width) = (shape[1], shape[2]);
    let label = match d.get_item("range_label").ok().filter(|l| !l.is_none()) {
        Some(l) => {
            // integer class indices 0..=255, as the cache writes them: a value beyond (300, -1)
            // or a fraction used to wrap or truncate silently
            let what = format!("{name}[\"range_label\"]");
            let l = np.call_method1("asarray", (l,))?;
            let shape: Vec<usize> = l
                .getattr("shape")?
                .extract()
                .map_err(|_| invalid(format!("{what}: expected H × W")))?;
            if shape != [height, width] {
                return Err(invalid(format!(
                    "{what}: {shape:?}, the image is {height} × {width}"
                )));
            }
            let flat = l.call_method1("reshape", (-1,))?;
            Some(
                crate::arrays::Ints::of(&flat, Some(height * width), &what)?
                    .to_classes(256, &what)?,
            )
        }
        None => None,
    };
    Ok(CachedRange {
        height,
        width,
        range: range.readonly().as_slice()?.to_vec(),
        label,
    })
}

fn strategy(name: &str) -> PyResult<RangeStrategy> {
    Ok(match name {
        "lasermix" => RangeStrategy::Lasermix,
        "lasermix-grid" => RangeStrategy::LasermixGrid,
        "cutmix" => RangeStrategy::Cutmix,
        "cutout" => RangeStrategy::Cutout,
        _ => {
            return Err(invalid(format!(
                "strategy={name:?}: the range-view mixes are \"lasermix\", \"lasermix-grid\", \"cutmix\" and \"cutout\""
            )))
        }
    })
}

/// One output as `mix --cache` writes it.
fn output<'py>(py: Python<'py>, img: CachedRange) -> PyResult<Bound<'py, PyDict>> {
    let (h, w) = (img.height, img.width);
    let points = py.detach(|| PointArrays::of(&img));
    let d = PyDict::new(py);
    d.set_item("range", vec1(py, img.range).reshape([5, h, w])?)?;
    if let Some(l) = img.label {
        d.set_item("range_label", vec2(py, l, w))?;
    }
    d.set_item("range_index", vec2(py, points.range_index, w))?;
    d.set_item("point_pixel", vec2(py, points.point_pixel, 2))?;
    if let Some(l) = points.point_label {
        d.set_item("point_label", vec1(py, l))?;
    }
    Ok(d)
}

/// Mixes two cached range images (dicts as `Cache[i]` gives them) as `lasermix mix --cache`
/// does: output 1 takes A's even row bands and B's odd ones (LaserMix), a checkerboard of bands ×
/// `azimuth_areas` column sectors (LaserMix-grid), or a box of half the height and width
/// (CutMix: from B; Cutout: emptied). `ignore` fills the labels of an image without them (the
/// cache's `ignore_index`).
#[pyfunction]
#[pyo3(signature = (a, b, *, strategy="lasermix", areas=None, azimuth_areas=None, seed=None, pair=Unsigned(0), ignore=Unsigned(0)))]
#[allow(clippy::too_many_arguments)]
fn mix_range_images<'py>(
    py: Python<'py>,
    a: &Bound<'py, PyAny>,
    b: &Bound<'py, PyAny>,
    strategy: &str,
    areas: Option<&Bound<'py, PyAny>>,
    azimuth_areas: Option<Unsigned<usize>>,
    seed: Option<Unsigned<u64>>,
    pair: Unsigned<u64>,
    ignore: Unsigned<u8>,
) -> PyResult<Bound<'py, PyTuple>> {
    let name = strategy;
    let strategy = self::strategy(strategy)?;
    // as the command line: an option the strategy would not use is refused, not ignored
    let banded = matches!(
        strategy,
        RangeStrategy::Lasermix | RangeStrategy::LasermixGrid
    );
    if areas.is_some() && !banded {
        return Err(invalid(format!(
            "areas: strategy={name:?} draws no bands (areas applies to \"lasermix\" and \"lasermix-grid\")"
        )));
    }
    if azimuth_areas.is_some() && strategy != RangeStrategy::LasermixGrid {
        return Err(invalid(format!(
            "azimuth_areas: strategy={name:?} draws no column sectors (azimuth_areas applies to \"lasermix-grid\")"
        )));
    }
    let (azimuth_areas, ignore) = (azimuth_areas.map_or(2, |a| a.0), ignore.0);
    let (fixed, list) = match areas {
        Some(a) => areas_arg(a)?,
        None => (None, vec![3, 4, 5, 6]),
    };
    if azimuth_areas == 0 {
        return Err(invalid("azimuth_areas=0: at least one column sector"));
    }
    let (ia, ib) = (image(a, "a")?, image(b, "b")?);
    if list.iter().chain(&fixed).any(|&n| n > ia.height) {
        return Err(invalid(format!(
            "areas={list:?}: more bands than the image's {} rows",
            ia.height
        )));
    }
    if azimuth_areas > ia.width {
        return Err(invalid(format!(
            "azimuth_areas={azimuth_areas}: more sectors than the image's {} columns",
            ia.width
        )));
    }
    let (o1, o2, draw) = py
        .detach(|| {
            mix_images(
                &ia,
                &ib,
                strategy,
                &list,
                fixed,
                azimuth_areas,
                ignore,
                &mut rng(seed, pair),
            )
        })
        .or_raise()?;
    let (d1, d2) = (output(py, o1)?, output(py, o2)?);
    let text = serde_json::to_string(&draw).map_err(|e| invalid(e.to_string()))?;
    let draw = py.import("json")?.call_method1("loads", (text,))?;
    d1.set_item("draw", &draw)?;
    d2.set_item("draw", draw)?;
    PyTuple::new(py, [d1, d2])
}
