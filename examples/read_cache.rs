//! Converts a dataset into a cache of range images and cylindrical voxels, then reads it back
//! as another tool would: the manifest, and each scan's arrays.
//!
//! `cargo run --release --example read_cache [ROOT]` (default: the SemanticKITTI fixture, into a
//! temporary folder).

use lasermix::convert::ConvertSpec;
use lasermix::{Cache, Dataset, LoadOptions, OpenOptions};

fn main() -> Result<(), lasermix::Error> {
    let root = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "fixtures/semantickitti-tiny".into());
    let ds = Dataset::open(root.as_ref(), &OpenOptions::default())?;
    let out = std::env::temp_dir().join(format!("lasermix-example-cache-{}", std::process::id()));
    let spec = ConvertSpec {
        range: Some(lasermix::input::presets::range(ds.kind)),
        voxel: Some(lasermix::input::presets::voxel(ds.kind)),
        indexing: Default::default(),
        load: LoadOptions::default(),
        sensor: None,
    };
    let all: Vec<usize> = (0..ds.scans.len()).collect();
    let report = lasermix::convert::run(&ds, &all, &spec, &out, &|_, _| {});
    // the manifest, written last, makes the folder a cache
    let manifest = lasermix::convert::manifest(&ds, &spec, &report);
    let path = out.join(lasermix::output::cache::files::MANIFEST);
    lasermix::output::cache::manifest::write_manifest(&path, &manifest)?;
    println!(
        "converted {} scans into {} ({} failed)",
        report.done,
        out.display(),
        report.failed
    );

    let cache = Cache::open(&out)?;
    for entry in &cache.manifest().scans {
        let scan = cache.scan(&entry.id)?;
        let range = scan.range()?; // [5, H, W]: range, x, y, z, intensity
        let pixels = scan.point_pixel()?; // [N, 2]
        let cells = scan.voxel_cells()?; // [V, 3]
        println!(
            "{}: range {:?}, {} points, {} occupied cells",
            entry.id,
            range.shape(),
            pixels.shape()[0],
            cells.shape()[0]
        );
        assert_eq!(pixels.shape()[0], entry.points);
    }
    std::fs::remove_dir_all(&out).map_err(|e| lasermix::Error::io(&out, e))?;
    Ok(())
}
