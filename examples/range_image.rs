//! Opens a dataset, loads its first scan and projects it into a range image as
//! semantic-kitti-api does, with the dataset's preset.
//!
//! `cargo run --release --example range_image [ROOT]` (default: the SemanticKITTI fixture).

use lasermix::{Dataset, LoadOptions, OpenOptions};

fn main() -> Result<(), lasermix::Error> {
    let root = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "fixtures/semantickitti-tiny".into());
    let ds = Dataset::open(root.as_ref(), &OpenOptions::default())?;
    let first = ds.scans.first().expect("the dataset lists no scan");
    let scan = ds.load(first, LoadOptions::default())?.scan;
    let spec = lasermix::input::presets::range(ds.kind);
    let image = lasermix::project(&scan, &spec);
    let filled = image.index.iter().filter(|&&i| i >= 0).count();
    println!(
        "{} scan {}: {} points, range image {}x{} (FOV {:+}° / {:+}°), {} pixels filled",
        ds.kind.name(),
        first.id,
        scan.len(),
        spec.height,
        spec.width,
        spec.fov_up,
        spec.fov_down,
        filled
    );
    // every point has a pixel; a pixel holds the nearest of the points that fall in it
    assert_eq!(image.point_pixel.len(), scan.len());
    assert!(filled > 0 && filled <= scan.len());
    Ok(())
}
