//! `lasermix convert`: cache range images and voxel grids.

use super::select::SelectArgs;
use super::values::{
    byte_size, check_range_budget, jobs, shard, Fov, Grid, RangeSize, RowsArg, VoxelBounds,
};
use super::{DatasetArgs, Outcome, Printer};
use lasermix::convert::{self, ConvertSpec};
use lasermix::input::labels::ClassIndexing;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct ConvertArgs {
    #[command(flatten)]
    pub dataset: DatasetArgs,
    #[command(flatten)]
    pub sensor: super::args::SensorOpts,
    /// Cache directory
    #[arg(long)]
    pub out: PathBuf,
    /// Range image size HxW (preset: 64x2048, nuScenes 32x1920; a sensor's beams x width)
    #[arg(long, value_name = "HxW")]
    pub range: Option<RangeSize>,
    /// Most bytes one scan's range image may need (33 per pixel); a larger --range is refused
    #[arg(long, value_name = "BYTES", default_value = "1G", value_parser = byte_size)]
    pub max_scan_bytes: u64,
    /// Vertical field of view in degrees, UP,DOWN, of rows by inclination (preset: 3,-25; a
    /// sensor's beams widened by half a beam spacing); given where rows would be by ring, they
    /// are by inclination (refused with --rows ring)
    #[arg(long, value_name = "UP,DOWN", allow_hyphen_values = true)]
    pub fov: Option<Fov>,
    /// How rows are chosen (preset: ring where the scans have a ring column, as nuScenes and
    /// most recordings do; else inclination)
    #[arg(long, value_enum)]
    pub rows: Option<RowsArg>,
    /// Voxel grid R,A,Z (preset: 240,180,20; Cylinder3D's own is 480,360,32)
    #[arg(long, value_name = "R,A,Z")]
    pub voxel: Option<Grid>,
    /// Voxel bounds RMIN,RMAX,AMIN,AMAX,ZMIN,ZMAX (angles in radians; preset 0,50,-pi,pi,-4,2;
    /// nuScenes 0,50,-pi,pi,-5,3)
    #[arg(
        long,
        value_name = "RMIN,RMAX,AMIN,AMAX,ZMIN,ZMAX",
        allow_hyphen_values = true
    )]
    pub voxel_bounds: Option<VoxelBounds>,
    /// Cylinder3D's vote: the ignore class votes like a class and wins its ties
    #[arg(long)]
    pub vote_ignore: bool,
    /// Write mmdet3d-style class indices (0..C-1, ignore = C) instead of 0 = ignore, 1..C
    #[arg(long)]
    pub mmdet3d_labels: bool,
    /// Skip the range image files (range, range_index, point_pixel, range_label)
    #[arg(long)]
    pub no_range: bool,
    /// Skip the voxel files (voxel_coord, voxel_cells, voxel_label)
    #[arg(long)]
    pub no_voxel: bool,
    #[command(flatten)]
    pub select: SelectArgs,
    /// Worker threads (0 = one per core)
    #[arg(long, default_value_t = 0, value_parser = jobs())]
    pub jobs: usize,
    /// Convert shard I of N (0-based; scans sorted by id, dealt round robin), or `auto` to take I
    /// and N from a Slurm job array or a Kubernetes Indexed Job; merge with `lasermix merge`
    #[arg(long, value_name = "I/N|auto", value_parser = shard)]
    pub shard: Option<lasermix::output::shard::Shard>,
    /// Check the sources of already converted scans by sha256 too (not only size and mtime), and
    /// record the sha256 of the sources of every scan converted
    #[arg(long)]
    pub verify: bool,
    /// Write PNG pictures of the first N scans selected under CACHE/preview (with --shard, those of
    /// them the shard converts)
    #[arg(long, value_name = "N", default_value_t = 0, value_parser = super::values::count(0..))]
    pub preview: usize,
    /// No progress bar and no text summary
    #[arg(long)]
    pub quiet: bool,
    /// Print a JSON summary (scans done, skipped, failed, seconds)
    #[arg(long)]
    pub json: bool,
    /// Replace a cache of other parameters in CACHE (only those; anything else there is refused)
    #[arg(long)]
    pub overwrite: bool,
}

/// Checks the sizes given before any dataset is opened: a `--range` whose image would need more
/// than `--max-scan-bytes` per scan is refused. (The voxel grid costs per point, not per cell:
/// its keys fit 48 bits for any `--voxel` up to 65536 per side.)
fn check_sizes(a: &ConvertArgs) -> anyhow::Result<()> {
    if let (Some(r), false) = (a.range, a.no_range) {
        check_range_budget(r.height, r.width, a.max_scan_bytes).map_err(anyhow::Error::msg)?;
    }
    Ok(())
}

/// `--no-range` writes no range image: the options that choose, shape or draw one are refused
/// with it rather than ignored.
fn check_no_range(a: &ConvertArgs) -> anyhow::Result<()> {
    if !a.no_range {
        return Ok(());
    }
    let given: Vec<&str> = [
        ("--sensor", a.sensor.sensor.is_some()),
        ("--range", a.range.is_some()),
        ("--fov", a.fov.is_some()),
        ("--rows", a.rows.is_some()),
        ("--preview", a.preview > 0),
    ]
    .iter()
    .filter(|(_, on)| *on)
    .map(|(flag, _)| *flag)
    .collect();
    if !given.is_empty() {
        anyhow::bail!(
            "{} {} the range image (--preview draws it), and --no-range writes none",
            given.join(", "),
            if given.len() == 1 {
                "concerns"
            } else {
                "concern"
            }
        );
    }
    Ok(())
}

/// Resolves the arguments against the dataset's presets and the sensor (`--sensor`, measured on
/// up to 4 scans per recording topic with `auto`).
fn resolve(
    a: &ConvertArgs,
    ds: &lasermix::input::dataset::Dataset,
) -> anyhow::Result<(ConvertSpec, lasermix::input::sensor::Decided)> {
    let decided = if a.no_range {
        lasermix::input::sensor::decide(ds, None, &[])?
    } else {
        lasermix::input::sensor::detect(ds, a.sensor.sensor.clone(), a.dataset.load_options(), 4)?
    };
    let (mut rs, mut vs) = (
        decided.range,
        lasermix::input::presets::voxel(ds.source.scans),
    );
    if let Some(r) = a.range {
        (rs.height, rs.width) = (r.height, r.width);
    }
    if let Some(f) = a.fov {
        (rs.fov_up, rs.fov_down) = (f.up, f.down);
    }
    if let Some(r) = a.rows {
        rs.rows = r.into();
    }
    if !a.no_range {
        // convert's range-image line says which rows were made
        let ring_given = a.rows == Some(RowsArg::Ring);
        let beams = decided.range.height;
        super::args::ring_rows_or_inclination(
            &mut rs.rows,
            beams,
            a.range,
            a.fov.is_some(),
            ring_given,
        )?;
    }
    // the image the sensor gives (a sensor file, a recorded sensor) within --max-scan-bytes too
    if a.range.is_none() && !a.no_range {
        lasermix::core::limits::check_range(rs.height, rs.width, a.max_scan_bytes).map_err(
            |e| {
                anyhow::anyhow!(
                    "{}: {e}; give a smaller --range or raise --max-scan-bytes",
                    super::advice::how(&decided.how)
                )
            },
        )?;
    }
    if let Some(g) = a.voxel {
        vs.grid = g.0;
    }
    if let Some(b) = a.voxel_bounds {
        (vs.min, vs.max) = (b.min, b.max);
    }
    vs.vote_ignore = a.vote_ignore;
    let spec = ConvertSpec {
        range: (!a.no_range).then_some(rs),
        voxel: (!a.no_voxel).then_some(vs),
        indexing: if a.mmdet3d_labels {
            ClassIndexing::Mmdet3d
        } else {
            ClassIndexing::Ignore0
        },
        load: a.dataset.load_options(),
        sensor: decided.sensor.clone().filter(|_| !a.no_range),
    };
    Ok((spec, decided))
}

pub fn run(a: ConvertArgs) -> anyhow::Result<Outcome> {
    let p = Printer {
        json: a.json,
        quiet: a.quiet,
    };
    check_sizes(&a)?;
    check_no_range(&a)?;
    let ds = a.dataset.open()?;
    let (spec, decided) = resolve(&a, &ds)?;
    guard(&a, &spec, ds.kind, ds.source)?;
    super::advice::warn_sensor(&p, &decided);
    // the image as written: the sensor's, or what --range, --fov and --rows made of it
    if let (Some(r), Some(_)) = (&spec.range, &spec.sensor) {
        p.line(format!(
            "range image {}x{}, FOV {:+.2}° / {:+.2}°, rows by {}, for {}",
            r.height,
            r.width,
            r.fov_up,
            r.fov_down,
            r.rows.name(),
            super::advice::how(&decided.how)
        ));
    }
    let mut indices: Vec<usize> = (0..ds.scans.len()).collect();
    let list_missing = a.select.apply(&p, &ds, &mut indices)?;
    if indices.is_empty() && a.select.narrowed() {
        anyhow::bail!(
            "{} selects no scan of {} ({} scans in {})",
            match (&a.select.list, a.select.sequences.is_empty()) {
                (Some(l), true) => format!("--list {}", l.display()),
                (Some(l), false) => format!("--sequences with --list {}", l.display()),
                (None, _) => "--sequences".to_string(),
            },
            ds.root.display(),
            ds.scans.len(),
            super::select::found_sequences(&ds)
        );
    }
    // rows by ring on scans without a ring column would fail every scan: told once, exit 2
    if let (Some(r), Some(&first)) = (&spec.range, indices.first()) {
        if r.rows == lasermix::geometry::range_image::Rows::Ring {
            let scan = &ds.scans[first];
            if let Ok(l) = ds.load(scan, a.dataset.load_options()) {
                if l.scan.ring.is_none() {
                    anyhow::bail!(
                        "rows by ring need a ring column, and the first scan selected, {} of {}, has none: use --rows inclination",
                        lasermix::input::paths::printable(&scan.id, false),
                        ds.root.display()
                    );
                }
            }
        }
    }
    // the previews are of the first N scans selected, whichever shard converts them
    let preview_of: std::collections::HashSet<usize> =
        indices.iter().take(a.preview).copied().collect();
    let shard = a.shard.map(|s| (s.index, s.count));
    // what all shards of the run deal, recorded by each so that merge can tell them apart
    let mut dealt = None;
    if let Some(s) = a.shard {
        let ids: Vec<&str> = indices.iter().map(|&i| ds.scans[i].id.as_str()).collect();
        dealt = Some(lasermix::output::shard::Dealt::of(&ids));
        indices = super::select::deal(&p, &ds, indices, s);
    }
    // everything is checked: only now is the cache created (a refused run leaves no folder) and
    // locked, one writer per cache (or per shard), from before the first deletion to the end
    let _lock =
        lasermix::output::folder::lock_out(&a.out, a.shard, &lasermix::output::lock::CONVERT)?;
    // another writer may have written between the check and the lock
    guard(&a, &spec, ds.kind, ds.source)?;
    let manifest_path = lasermix::output::cache::manifest::manifest_path(&a.out, shard);
    let own = |p: &std::path::Path| p.file_name().map(|n| n.to_string_lossy().into_owned());
    let mine = a.shard.map(|_| {
        let dirs: Vec<String> = indices
            .iter()
            .map(|&i| lasermix::input::paths::scan_dir(ds.kind, &ds.scans[i].id))
            .collect();
        let previews: Vec<String> = indices
            .iter()
            .flat_map(|&i| lasermix::output::cache::writer::preview_names(ds.kind, &ds.scans[i]))
            .collect();
        (own(&manifest_path).unwrap_or_default(), dirs, previews)
    });
    lasermix::output::folder::ready_cache(
        &a.out,
        a.overwrite,
        mine.as_ref().map(
            |(manifest, scan_dirs, previews)| lasermix::output::folder::ShardFiles {
                manifest,
                scan_dirs,
                previews,
            },
        ),
    )?;
    lasermix::output::cache::writer::clean_stale(
        &a.out,
        &own(&manifest_path).into_iter().collect::<Vec<_>>(),
    );
    let preview_scans: Vec<usize> = indices
        .iter()
        .copied()
        .filter(|i| preview_of.contains(i))
        .collect();
    let previews: Vec<String> = preview_scans
        .iter()
        .flat_map(|&i| lasermix::output::cache::writer::preview_names(ds.kind, &ds.scans[i]))
        .collect();
    lasermix::output::cache::writer::clean_stale(&a.out.join("preview"), &previews);
    let start = std::time::Instant::now();
    let pb = p.progress(indices.len(), "convert");
    let report = super::pool(a.jobs)?.install(|| {
        convert::run_with(&ds, &indices, &spec, &a.out, a.verify, &|r, res| {
            if let Err(e) = res {
                pb.suspend(|| p.fail_error(format!("scan {}", r.id), e));
            }
            pb.inc(1);
        })
    });
    pb.finish_and_clear();
    let mut manifest = convert::manifest(&ds, &spec, &report);
    manifest.shard = a
        .shard
        .zip(dealt)
        .map(|(s, d)| lasermix::output::shard::ShardRecord::dealing(s, d));
    let ran: std::collections::HashSet<&str> =
        indices.iter().map(|&i| ds.scans[i].id.as_str()).collect();
    let listed = ds.index_by_id();
    let may_keep = |id: &str| a.shard.is_none() && listed.contains_key(id);
    match convert::keep_previous(
        &mut manifest,
        &manifest_path,
        &a.out,
        ds.kind,
        &ran,
        &may_keep,
    ) {
        convert::Previous::OtherRoot { root, scans } => p.warn(format!(
            "the previous manifest of {} was made from another dataset root ({}): its {scans} \
             scans that this run did not convert are no longer listed (convert them again, from \
             this root)",
            a.out.display(),
            lasermix::input::paths::printable(&root, false)
        )),
        convert::Previous::Kept {
            dropped,
            first: Some(first),
            ..
        } => p.warn(format!(
            "the previous manifest {} listed {dropped} scans {} (first: {}): they are no longer \
             listed{}",
            manifest_path.display(),
            match a.shard {
                Some(s) => format!("that shard {s} is no longer dealt"),
                None => format!("that {} no longer holds", ds.root.display()),
            },
            lasermix::input::paths::printable(&first, false),
            if a.shard.is_some() {
                ""
            } else {
                " (their folders stay until --overwrite)"
            }
        )),
        _ => {}
    }
    lasermix::output::cache::manifest::write_manifest(&manifest_path, &manifest)?;
    // a scan that failed was reported once above; its preview would only fail again
    let failed: std::collections::HashSet<&str> =
        report.failures.iter().map(|f| f.id.as_str()).collect();
    for &i in &preview_scans {
        if failed.contains(ds.scans[i].id.as_str()) {
            continue;
        }
        if let Err(e) = lasermix::convert::preview::write_preview(&ds, &ds.scans[i], &spec, &a.out)
        {
            p.fail_error(format!("preview of {}", ds.scans[i].id), &e);
        }
    }
    if list_missing > 0 {
        p.warn(format!(
            "{list_missing} scans of --list are not in {}",
            ds.root.display()
        ));
    }
    let secs = start.elapsed().as_secs_f64();
    let origin: usize = report.entries.iter().map(|e| e.origin_points).sum();
    let invalid: usize = report.entries.iter().map(|e| e.dropped_points).sum();
    if invalid > 0 {
        p.warn(format!(
            "--drop-invalid dropped {invalid} points with a non-finite value (each scan's count is \
             in the manifest's dropped_points)"
        ));
    }
    // rows by ring give each return its own pixel unless the sensor turns more columns than the
    // image has (a VLP-16 at 5 Hz gives 3600 per ring, a 2048-column Ouster in 1024 mode); the
    // firings without a return that nuScenes keeps by the sensor share pixels whatever the width
    if let Some(rs) = spec
        .range
        .filter(|r| r.rows == lasermix::geometry::range_image::Rows::Ring)
    {
        let points: usize = report.entries.iter().map(|e| e.points).sum();
        let own: usize = report.entries.iter().filter_map(|e| e.filled_pixels).sum();
        let near: usize = report.entries.iter().map(|e| e.near_points).sum();
        let returns = points - near.min(points);
        if returns > 0 && (own as f64) < 0.9 * returns as f64 {
            let what = if near > 0 {
                format!(
                    "{returns} returns converted (the points but the {near} within {} m of the sensor)",
                    lasermix::geometry::range_image::NEAR_SENSOR_M
                )
            } else {
                format!("{points} points converted")
            };
            p.warn(format!(
                "only {own} of the {what} have a range-image pixel of their own ({:.0} %): the scans likely have more columns than the image's {}; give --range {}xW with the sensor's columns per turn (a sensor file's `width`)",
                100.0 * own as f64 / returns as f64,
                rs.width,
                rs.height
            ));
        }
    }
    let (damaged, unreadable) = (ds.warnings.len(), ds.failed.len());
    p.emit_json(&serde_json::json!({
        "done": report.done, "skipped": report.skipped, "failed": report.failed, "seconds": secs,
        "damaged_sources": damaged, "unreadable_sources": unreadable,
        "cache": a.out.display().to_string(), "manifest": manifest_path.display().to_string(),
        "shard": a.shard.map(|s| s.to_string()),
        "origin_points": origin, "dropped_points": invalid, "sensor": spec.sensor, "sensor_how": super::advice::how(&decided.how),
    }))?;
    p.line(format!(
        "converted {} scans, skipped {} already complete, {} failed, in {secs:.2} s -> {}",
        report.done,
        report.skipped,
        report.failed,
        a.out.display()
    ));
    // source files read only up to their damage, or not at all (reported as failed when the
    // dataset was opened): their lost scans are in no count above
    let mut lost = Vec::new();
    if damaged > 0 {
        lost.push(format!(
            "the scans after the damage in {damaged} of the recordings"
        ));
    }
    if unreadable > 0 {
        lost.push(format!(
            "the scans of {unreadable} of the source files, which could not be read"
        ));
    }
    if !lost.is_empty() {
        p.line(format!(
            "not converted: {} (reported above)",
            lost.join(", ")
        ));
    }
    if origin > 0 {
        p.line(format!(
            "dropped {origin} returns at the origin (x = y = z = 0, no return), never projected"
        ));
    }
    Ok(if report.failed > 0 || list_missing > 0 {
        Outcome::Partial
    } else {
        Outcome::Ok
    })
}

/// The output guard: the cache is outside the dataset, and holds no cache of other parameters
/// (unless `--overwrite`); a cache of the same parameters is resumed.
/// A cache another writer holds is refused naming it (`cache::lock::busy`).
fn guard(
    a: &ConvertArgs,
    spec: &ConvertSpec,
    kind: lasermix::core::kind::Kind,
    source: lasermix::core::kind::Source,
) -> anyhow::Result<()> {
    lasermix::output::folder::check_disjoint(&a.out, &[&a.dataset.root])?;
    let fp = lasermix::output::cache::manifest::fingerprint(&spec.params(kind, source));
    let checked = lasermix::output::folder::check_cache(&a.out, &fp, a.overwrite);
    Ok(lasermix::output::lock::unless_busy(
        &a.out,
        &lasermix::output::lock::CONVERT,
        checked,
    )?)
}
