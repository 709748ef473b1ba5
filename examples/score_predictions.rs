//! Scores predictions against a dataset's labels under SemanticKITTI's protocol: here the
//! "predictions" are the labels themselves with every tenth point turned into the first class,
//! so the mIoU is high but not 1.
//!
//! `cargo run --release --example score_predictions [ROOT]` (default: the SemanticKITTI fixture).

use lasermix::input::labels::ClassIndexing;
use lasermix::{Confusion, Dataset, LoadOptions, OpenOptions, Protocol};

fn main() -> Result<(), lasermix::Error> {
    let root = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "fixtures/semantickitti-tiny".into());
    let ds = Dataset::open(root.as_ref(), &OpenOptions::default())?;
    let mut confusion = Confusion::new(ds.label_map.num_classes());
    for r in ds.scans.iter().filter(|r| r.labels.is_some()) {
        let scan = ds.load(r, LoadOptions::default())?.scan;
        let (Some(raw), Some(path)) = (&scan.labels, &r.labels) else {
            continue;
        };
        // class indices as a model outputs them: 0 = ignore, 1..C
        let gt = ds.label_map.map_labels(raw, path, ClassIndexing::Ignore0)?;
        let pred: Vec<u8> = gt
            .iter()
            .enumerate()
            .map(|(i, &c)| if i % 10 == 0 { 1 } else { c })
            .collect();
        confusion.add(&gt, &pred);
    }
    let scores = confusion.score(Protocol::SemanticKitti);
    let miou = scores.miou.expect("no labeled point");
    println!(
        "{} points scored, mIoU {:.2} %, accuracy {:.2} %",
        scores.points,
        100.0 * miou,
        100.0 * scores.accuracy.unwrap_or(f64::NAN)
    );
    assert!(miou > 0.5 && miou < 1.0);
    Ok(())
}
