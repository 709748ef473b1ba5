//! `range_image` and `voxelize`: a scan given as numpy arrays, projected as semantic-kitti-api
//! does and voxelised as Cylinder3D does, by the library's `project` and `voxelize` — the arrays
//! `lasermix convert` writes into its cache.

use crate::arrays::{opt, scan_of, vec1, vec2, with_ints, Ints, Unsigned};
use crate::errors::invalid;
use lasermix::geometry::range_image::RingOrder;
use lasermix::{Kind, RangeSpec, Rows, VoxelSpec};
use numpy::{PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(range_image, m)?)?;
    m.add_function(wrap_pyfunction!(voxelize, m)?)?;
    Ok(())
}

/// A dataset kind by its name (`semantickitti`, `scribblekitti`, `nuscenes`, `mcap`).
pub fn kind(name: &str) -> PyResult<Kind> {
    [
        Kind::SemanticKitti,
        Kind::ScribbleKitti,
        Kind::NuScenes,
        Kind::Mcap,
    ]
    .into_iter()
    .find(|k| k.name() == name)
    .ok_or_else(|| {
        invalid(format!(
            "unknown dataset {name:?}: semantickitti, scribblekitti, nuscenes or mcap"
        ))
    })
}

/// The range image of a preset: a dataset's (`semantickitti`, `nuscenes`, ...) or a sensor's
/// (`os1-64`, `vlp16`, ...: one row per beam, as `--sensor` makes it).
fn preset_range(name: &str) -> PyResult<RangeSpec> {
    if let Ok(k) = kind(name) {
        return Ok(lasermix::input::presets::range(k));
    }
    if let Some(p) = lasermix::input::presets::sensor_named(name) {
        return Ok(lasermix::input::sensor::SensorRecord::preset(p, p.width).range());
    }
    let sensors: Vec<&str> = lasermix::input::presets::SENSORS
        .iter()
        .map(|p| p.name)
        .collect();
    Err(invalid(format!(
        "preset={name:?}: a dataset (semantickitti, scribblekitti, nuscenes) or a sensor ({})",
        sensors.join(", ")
    )))
}

/// A range image's geometry from a preset and the arguments that override it.
#[allow(clippy::too_many_arguments)]
pub fn range_spec(
    preset: &str,
    height: Option<usize>,
    width: Option<usize>,
    fov: Option<(f64, f64)>,
    rows: Option<&str>,
    ring_order: Option<&str>,
) -> PyResult<RangeSpec> {
    let mut spec = preset_range(preset)?;
    if let Some(h) = height {
        spec.height = h;
    }
    if let Some(w) = width {
        spec.width = w;
    }
    if let Some((up, down)) = fov {
        if !lasermix::geometry::range_image::valid_fov(up, down) {
            return Err(invalid(format!(
                "fov=({up}, {down}): (up, down) in degrees, -90 <= down < up <= 90"
            )));
        }
        spec.fov_up = up;
        spec.fov_down = down;
    }
    if let Some(r) = rows {
        spec.rows = match r {
            "inclination" => Rows::Inclination,
            "ring" => Rows::Ring,
            _ => return Err(invalid(format!("rows={r:?}: \"inclination\" or \"ring\""))),
        };
    }
    if let Some(o) = ring_order {
        spec.ring_order = match o {
            "bottom-first" => RingOrder::BottomFirst,
            "top-first" => RingOrder::TopFirst,
            _ => {
                return Err(invalid(format!(
                    "ring_order={o:?}: \"bottom-first\" (Velodyne, nuScenes) or \"top-first\" (Ouster, Hesai)"
                )))
            }
        };
    }
    if spec.height == 0 || spec.width == 0 {
        return Err(invalid(format!(
            "a range image of {} × {} pixels: height and width must be at least 1",
            spec.height, spec.width
        )));
    }
    lasermix::core::limits::check_range(
        spec.height,
        spec.width,
        lasermix::core::limits::DEFAULT_SCAN_BYTES,
    )
    .map_err(|e| invalid(format!("height={}, width={}: {e}", spec.height, spec.width)))?;
    Ok(spec)
}

/// The ring column a range image by ring rows needs (None for rows by inclination): one ring per
/// point, each a row of the image; an error names the argument (`what`) and the first that is not.
pub fn ring_rows(
    spec: &RangeSpec,
    ring: Option<&Bound<'_, PyAny>>,
    n: usize,
    what: &str,
) -> PyResult<Option<Vec<u16>>> {
    if spec.rows != Rows::Ring {
        return Ok(None);
    }
    let ring = ring.ok_or_else(|| {
        invalid(format!(
            "rows=\"ring\" needs the ring of every point ({what}=...)"
        ))
    })?;
    let h = spec.height;
    let values = Ints::of(ring, Some(n), what)?.to_i64_saturating()?;
    let mut out = Vec::with_capacity(n);
    for (i, &v) in values.iter().enumerate() {
        if !(0..h as i64).contains(&v) {
            return Err(invalid(format!(
                "{what}: ring {v} of point {i} does not fit a range image of {h} rows (rows by ring take one row per beam)"
            )));
        }
        out.push(v as u16);
    }
    Ok(Some(out))
}

/// The range image of a scan, as `lasermix convert` writes it and semantic-kitti-api's
/// `LaserScan` computes it.
#[pyfunction]
#[pyo3(signature = (points, labels=None, *, height=None, width=None, fov=None, rows=None, ring=None, ring_order=None, preset="semantickitti", ignore=0))]
#[allow(clippy::too_many_arguments)]
fn range_image<'py>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    labels: Option<&Bound<'py, PyAny>>,
    height: Option<Unsigned<usize>>,
    width: Option<Unsigned<usize>>,
    fov: Option<(f64, f64)>,
    rows: Option<&str>,
    ring: Option<&Bound<'py, PyAny>>,
    ring_order: Option<&str>,
    preset: &str,
    ignore: i64,
) -> PyResult<Bound<'py, PyDict>> {
    let spec = range_spec(preset, opt(height), opt(width), fov, rows, ring_order)?;
    let pts = crate::arrays::points(points, "points")?;
    let (n, c) = (pts.shape()[0], pts.shape()[1]);
    let labels = labels.map(|l| Ints::of(l, Some(n), "labels")).transpose()?;
    let ring = ring_rows(&spec, ring, n, "ring")?;
    let rows_slice = pts.as_slice()?;
    let (h, w) = (spec.height, spec.width);
    let (img, range, xyz, remission, point_pixel) = py.detach(|| -> PyResult<_> {
        let mut scan = scan_of(rows_slice, c, "points")?;
        scan.ring = ring;
        // returns at the origin (a sensor's no-returns) are left out, as every command drops
        // them on loading: no pixel of theirs, point_pixel (-1, -1)
        let mut kept = None;
        scan.drop_tracked(lasermix::core::scan::Scan::off_origin_mask, &mut kept);
        let mut img = lasermix::project(&scan, &spec);
        // range, x, y, z, intensity per pixel: the planes of convert's range.npy
        let hw = h * w;
        let (mut range, mut xyz, mut remission) =
            (vec![-1f32; hw], vec![-1f32; 3 * hw], vec![-1f32; hw]);
        for (p, &o) in img.index.iter().enumerate() {
            if o >= 0 {
                let o = o as usize;
                range[p] = img.depth[o];
                xyz[3 * p] = scan.x[o];
                xyz[3 * p + 1] = scan.y[o];
                xyz[3 * p + 2] = scan.z[o];
                remission[p] = scan.intensity[o];
            }
        }
        // the index and point_pixel of the points given, origin returns included
        let point_pixel = match &kept {
            None => img.point_pixel.as_flattened().to_vec(),
            Some(k) => {
                for o in img.index.iter_mut().filter(|o| **o >= 0) {
                    *o = k[*o as usize] as i32;
                }
                let mut all = vec![[-1i32; 2]; n];
                for (j, &i) in k.iter().enumerate() {
                    all[i as usize] = img.point_pixel[j];
                }
                all.as_flattened().to_vec()
            }
        };
        Ok((img, range, xyz, remission, point_pixel))
    })?;
    let out = PyDict::new(py);
    out.set_item("range", vec2(py, range, w))?;
    out.set_item("xyz", vec1(py, xyz).reshape([h, w, 3])?)?;
    out.set_item("remission", vec2(py, remission, w))?;
    let mask: Vec<bool> = img.index.iter().map(|&o| o >= 0).collect();
    out.set_item("mask", vec2(py, mask, w))?;
    out.set_item("point_pixel", vec2(py, point_pixel, 2))?;
    if let Some(l) = &labels {
        with_ints!(l, |a: T| {
            let fill = T::try_from(ignore)
                .map_err(|_| invalid(format!("ignore={ignore} does not fit the labels' dtype")))?;
            let label = py.detach(|| img.gather(a, fill));
            out.set_item("label", vec2(py, label, w))?;
        });
    }
    out.set_item("index", vec2(py, img.index, w))?;
    Ok(out)
}

/// A voxel grid's geometry from a preset and the arguments that override it.
fn voxel_spec(
    preset: &str,
    grid: Option<[usize; 3]>,
    min: Option<[f64; 3]>,
    max: Option<[f64; 3]>,
    vote_ignore: bool,
) -> PyResult<VoxelSpec> {
    let mut spec = lasermix::input::presets::voxel(kind(preset)?);
    spec.grid = grid.unwrap_or(spec.grid);
    spec.min = min.unwrap_or(spec.min);
    spec.max = max.unwrap_or(spec.max);
    spec.vote_ignore = vote_ignore;
    let side = 2..=lasermix::core::limits::MAX_SIDE;
    if !spec.grid.iter().all(|g| side.contains(g)) {
        return Err(invalid(format!(
            "grid={:?}: 2 to {} cells along each axis (Cylinder3D divides by grid − 1)",
            spec.grid,
            side.end()
        )));
    }
    for k in 0..3 {
        if !(spec.min[k].is_finite() && spec.max[k].is_finite() && spec.min[k] < spec.max[k]) {
            return Err(invalid(format!(
                "min={:?}, max={:?}: finite bounds with min < max on each axis",
                spec.min, spec.max
            )));
        }
    }
    Ok(spec)
}

/// Cylindrical voxels of a scan, as `lasermix convert` writes them and Cylinder3D computes them.
#[pyfunction]
#[pyo3(signature = (points, labels=None, *, grid=None, min=None, max=None, vote_ignore=false, preset="semantickitti"))]
#[allow(clippy::too_many_arguments)]
fn voxelize<'py>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    labels: Option<&Bound<'py, PyAny>>,
    grid: Option<[Unsigned<usize>; 3]>,
    min: Option<[f64; 3]>,
    max: Option<[f64; 3]>,
    vote_ignore: bool,
    preset: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let spec = voxel_spec(preset, grid.map(|g| g.map(|u| u.0)), min, max, vote_ignore)?;
    let pts = crate::arrays::points(points, "points")?;
    let (n, c) = (pts.shape()[0], pts.shape()[1]);
    let classes = match labels {
        Some(l) => Some(Ints::of(l, Some(n), "labels")?.to_classes(256, "labels")?),
        None => None,
    };
    let rows_slice = pts.as_slice()?;
    let vox = py.detach(|| -> PyResult<_> {
        let scan = scan_of(rows_slice, c, "points")?;
        Ok(lasermix::voxelize(
            &scan.x,
            &scan.y,
            &scan.z,
            classes.as_deref(),
            &spec,
        ))
    })?;
    let out = PyDict::new(py);
    out.set_item(
        "point_cell",
        vec2(py, vox.point_cell.as_flattened().to_vec(), 3),
    )?;
    out.set_item("cells", vec2(py, vox.cells.as_flattened().to_vec(), 3))?;
    if classes.is_some() {
        out.set_item("label", vec1(py, vox.labels))?;
    }
    Ok(out)
}
