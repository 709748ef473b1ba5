//! Mixes two scans of a dataset with LaserMix (4 inclination areas between +3° and −25°) and
//! writes both outputs as KITTI `.bin` and `.label` files.
//!
//! `cargo run --release --example lasermix_pair [ROOT [OUT]]` (default: the SemanticKITTI fixture,
//! into a temporary folder).

use lasermix::input::formats::kitti;
use lasermix::{Dataset, LoadOptions, OpenOptions, PitchRange};
use std::path::PathBuf;

fn main() -> Result<(), lasermix::Error> {
    let mut args = std::env::args().skip(1);
    let root = args
        .next()
        .unwrap_or_else(|| "fixtures/semantickitti-tiny".into());
    let out: PathBuf = args
        .next()
        .map(PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("lasermix-example-pair"));
    let ds = Dataset::open(root.as_ref(), &OpenOptions::default())?;
    assert!(
        ds.scans.len() >= 2,
        "the dataset lists fewer than two scans"
    );
    let a = ds.load(&ds.scans[0], LoadOptions::default())?.scan;
    let b = ds.load(&ds.scans[1], LoadOptions::default())?.scan;
    // the areas of A's points: 0 at the top
    let areas = lasermix::areas(&a, 4, PitchRange::SEMANTICKITTI);
    let mut per_area = [0usize; 4];
    for &k in &areas {
        per_area[k as usize] += 1;
    }
    println!("A's points per area (top first): {per_area:?}");
    // output 1: the even areas from A, the odd ones from B; output 2 the complement
    let (one, two) = lasermix::lasermix(&a, &b, 4, PitchRange::SEMANTICKITTI);
    std::fs::create_dir_all(&out).map_err(|e| lasermix::Error::io(&out, e))?;
    for (name, picks) in [("000000", &one), ("000001", &two)] {
        let mixed = picks.gather(&a, &b);
        kitti::write_bin(&out.join(format!("{name}.bin")), &mixed)?;
        if let Some(labels) = &mixed.labels {
            kitti::write_label(&out.join(format!("{name}.label")), labels)?;
        }
        println!("{}: {} points", out.join(name).display(), mixed.len());
    }
    assert_eq!(
        one.len() + two.len(),
        a.len() + b.len(),
        "every point goes to one output"
    );
    Ok(())
}
