//! Arguments shared by the subcommands that read a dataset, and their resolution into library options.

use super::values::KindArg;
use lasermix::input::dataset::{Dataset, LoadOptions, OpenOptions};
use std::path::PathBuf;

#[derive(clap::Args, Debug, Clone)]
pub struct DatasetArgs {
    /// Dataset root (SemanticKITTI/ScribbleKITTI root with sequences/, nuScenes dataroot, .mcap, or one .bin/.pcd.bin)
    pub root: PathBuf,
    #[command(flatten)]
    pub opts: DatasetOpts,
}

/// How to read a dataset, apart from where it is.
#[derive(clap::Args, Debug, Clone)]
pub struct DatasetOpts {
    /// Dataset kind (detected from the layout when omitted)
    #[arg(long = "dataset", value_enum)]
    pub kind: Option<KindArg>,
    /// KITTI label folder inside each sequence (default: labels, or scribbles for ScribbleKITTI)
    #[arg(long)]
    pub label_dir: Option<String>,
    /// nuScenes version folder (default: v1.0-trainval, v1.0-mini or v1.0-test, whichever exists)
    #[arg(long)]
    pub version: Option<String>,
    /// MCAP topic to read (repeatable; default: every PointCloud2 topic)
    #[arg(long = "topic")]
    pub topics: Vec<String>,
    /// A label configuration in the format of semantic-kitti.yaml, replacing the built-in map
    #[arg(long)]
    pub label_config: Option<PathBuf>,
    /// Drop points with non-finite values (counted and reported) instead of failing the scan
    #[arg(long)]
    pub drop_invalid: bool,
    /// The largest MCAP record (message or chunk, compressed or not) and decoded scan accepted, in
    /// bytes; a recording declaring more is refused [default: 536870912, i.e. 512 MiB]
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub max_record_bytes: Option<u64>,
    /// Follow symbolic links in a nuScenes dataroot that lead outside it (e.g. a samples/ folder
    /// linked from another disk); refused by default, as a downloaded dataset is untrusted
    #[arg(long)]
    pub follow_symlinks: bool,
}

/// `--sensor`, for the commands that make range images (convert, mix, info's report).
#[derive(clap::Args, Debug, Clone)]
pub struct SensorOpts {
    /// The sensor the range image is made for: a preset (beams, vertical FOV, width, ring order;
    /// see docs/formats.md: hdl64, vlp16, vlp32, os1-64, os1-64-gen1, pandar64, xt32, …, or the
    /// model's name, as VLP-32C), a sensor file (YAML/JSON definition, or Ouster's metadata
    /// JSON) or `auto` (beams and FOV measured from the scans, snapped to a preset when one
    /// matches) [default: auto for MCAP recordings and single files; a SemanticKITTI,
    /// ScribbleKITTI or nuScenes dataset keeps its own preset]. Those of --range, --fov, --rows
    /// and --pitch this command takes still override it
    #[arg(long, value_name = "SENSOR", value_parser = super::values::sensor_choice())]
    pub sensor: Option<lasermix::input::sensor::Choice>,
}

impl DatasetArgs {
    pub fn open(&self) -> anyhow::Result<Dataset> {
        self.opts.open(&self.root)
    }
    pub fn load_options(&self) -> LoadOptions {
        self.opts.load_options()
    }
}

/// Refuses a folder whose scans are unfinished ([`lasermix::output::unfinished`]).
pub fn refuse_unfinished(root: &std::path::Path) -> anyhow::Result<()> {
    Ok(lasermix::output::unfinished::check(root)?)
}

/// Reports what a cache lacks ([`lasermix::output::cache::manifest::Manifest::losses`]) as
/// failures (exit 1), as a dataset's unreadable and damaged source files are reported when it is
/// opened.
pub fn cache_losses(p: &super::Printer, losses: &[lasermix::output::cache::manifest::Loss]) {
    for l in losses {
        p.fail(&l.item, &l.why);
        super::mark_failed();
    }
}

impl DatasetOpts {
    pub fn open(&self, root: &std::path::Path) -> anyhow::Result<Dataset> {
        refuse_unfinished(root)?;
        // a missing file or a folder is named with its option (a bad file's content names the file)
        if let Some(c) = self.label_config.as_ref().filter(|c| !c.is_file()) {
            let what = if c.exists() {
                "not a file"
            } else {
                "no such file"
            };
            anyhow::bail!("--label-config {}: {what} (give a label configuration in the format of semantic-kitti.yaml)", c.display());
        }
        let opts = OpenOptions {
            kind: self.kind.map(Into::into),
            label_dir: self.label_dir.clone(),
            version: self.version.clone(),
            topics: self.topics.clone(),
            label_config: self.label_config.clone(),
            max_record_bytes: self.max_record_bytes,
            follow_symlinks: self.follow_symlinks,
        };
        let ds = Dataset::open(root, &opts).map_err(|e| cache_given(root, e))?;
        // a damaged recording whose complete messages are kept has still lost scans: a failure
        // (exit 1), whose scans before the damage are read
        for w in &ds.warnings {
            let (file, what) = w.split_once(": ").unwrap_or((w, "damaged"));
            super::failure(file, what);
        }
        for f in &ds.failed {
            // `FILE: what is wrong`: the file is the item that failed
            let text = super::advice::explain_reported(f);
            let (file, what) = text.split_once(": ").unwrap_or((&text, "cannot be read"));
            super::failure(file, &format!("{what} (its scans are left out)"));
        }
        if !ds.failed.is_empty() || !ds.warnings.is_empty() {
            super::mark_failed();
        }
        // damage past a recording's data section loses no scan: a warning
        for w in &ds.summary_damage {
            super::warning(w);
        }
        Ok(ds)
    }
    pub fn load_options(&self) -> LoadOptions {
        LoadOptions {
            drop_invalid: self.drop_invalid,
            max_record_bytes: self.max_record_bytes,
        }
    }
}

/// [`ring_rows_or_inclination`] for a command without `--rows` (stats, eval), its line printed.
pub fn rows_for_image(
    p: &super::Printer,
    range: &mut lasermix::geometry::range_image::RangeSpec,
    given: Option<super::values::RangeSize>,
    fov: bool,
) -> anyhow::Result<()> {
    let beams = range.height;
    if let Some(why) = ring_rows_or_inclination(&mut range.rows, beams, given, fov, false)? {
        p.line(why);
    }
    Ok(())
}

/// Rows by ring are one per beam: an image of another height than the sensor's `beams` (the
/// `--range` given) would leave rows empty or refuse every scan, and a vertical FOV (`--fov`)
/// would change nothing. Asked for either, the image's rows are placed by inclination over the
/// FOV instead (`rows` becomes Inclination; the returned line says why), unless rows by ring were
/// asked for by name (`ring_given`, convert's `--rows ring`): that is refused.
pub fn ring_rows_or_inclination(
    rows: &mut lasermix::geometry::range_image::Rows,
    beams: usize,
    range: Option<super::values::RangeSize>,
    fov: bool,
    ring_given: bool,
) -> anyhow::Result<Option<String>> {
    use lasermix::geometry::range_image::Rows;
    if *rows != Rows::Ring {
        return Ok(None);
    }
    let why = match range.filter(|r| r.height != beams) {
        Some(r) => format!(
            "--range {}x{} asks for {} rows of the sensor's {beams} beams (rows by ring are one per beam)",
            r.height, r.width, r.height
        ),
        None if fov => "--fov places rows by a vertical FOV (rows by ring take none)".to_string(),
        None => return Ok(None),
    };
    if ring_given {
        anyhow::bail!(
            "--rows ring: {why}; give --range {beams}xW (any width) without --fov, or --rows inclination"
        );
    }
    *rows = Rows::Inclination;
    Ok(Some(format!("rows by inclination: {why}")))
}
/// A command that reads datasets given a convert cache: said so, with what reads a cache (or, for
/// a cache whose conversion stopped before its manifest, how to finish it).
fn cache_given(root: &std::path::Path, e: lasermix::Error) -> anyhow::Error {
    let is_dataset_error = matches!(e, lasermix::Error::NotADataset { .. });
    if !is_dataset_error || !root.join("scans").is_dir() {
        return e.into();
    }
    let manifest = lasermix::output::cache::files::MANIFEST;
    if lasermix::output::cache::describe::is_cache(root) {
        anyhow::anyhow!(
            "{}: a lasermix cache, not a dataset: this command reads datasets (info, stats and mix --cache read caches); give the dataset it was converted from",
            root.display()
        )
    } else {
        anyhow::anyhow!(
            "{}: looks like a lasermix cache whose conversion did not finish (scans/, no {manifest}): rerun that convert, which resumes, or `lasermix merge` it if it was sharded",
            root.display()
        )
    }
}
