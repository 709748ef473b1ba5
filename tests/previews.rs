//! Previews carry a legend (issue 11, UX): label pictures show the colour of every class that
//! appears, source pictures the A and B colours, range pictures the perceptual colour map viridis
//! fitted to the data (its 1st–99th percentile of range), so that an indoor scan of a few metres is
//! not one colour, with a scale bar. Empty pixels are white everywhere, never the black of
//! `unlabeled` (issue 25, point 8).

mod common;
use common::{run, s};
use lasermix::input::formats::kitti;
use lasermix::input::labels::LabelMap;
use std::collections::BTreeSet;
use std::path::Path;

/// A decoded RGB picture.
struct Png {
    width: usize,
    height: usize,
    rgb: Vec<u8>,
    /// the words of its legend (its `legend` text chunk)
    legend: String,
}

impl Png {
    fn read(path: &Path) -> Png {
        let dec = png::Decoder::new(std::fs::File::open(path).unwrap());
        let mut r = dec.read_info().unwrap();
        let mut buf = vec![0; r.output_buffer_size()];
        let legend = r
            .info()
            .uncompressed_latin1_text
            .iter()
            .find(|t| t.keyword == "legend")
            .map_or(String::new(), |t| t.text.clone());
        let info = r.next_frame(&mut buf).unwrap();
        assert_eq!(info.color_type, png::ColorType::Rgb, "{}", path.display());
        buf.truncate(info.buffer_size());
        Png {
            width: info.width as usize,
            height: info.height as usize,
            rgb: buf,
            legend,
        }
    }
    fn px(&self, x: usize, y: usize) -> [u8; 3] {
        let p = 3 * (y * self.width + x);
        [self.rgb[p], self.rgb[p + 1], self.rgb[p + 2]]
    }
    /// The colours in rows `rows`.
    fn colours(&self, rows: std::ops::Range<usize>) -> BTreeSet<[u8; 3]> {
        rows.flat_map(|y| (0..self.width).map(move |x| (x, y)))
            .map(|(x, y)| self.px(x, y))
            .collect()
    }
}

/// The height of the range-view part of a preview of an `h`-row range image (rows repeated to at
/// least 256 pixels, as `render::range_view::row_repeat` states).
fn view_height(h: usize) -> usize {
    h * (256 / h).max(1)
}

fn convert(root: &Path, out: &Path) {
    let (code, _, err) = run(&[
        "convert",
        s(root),
        "--out",
        s(out),
        "--no-voxel",
        "--preview",
        "1",
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
}

#[test]
fn a_label_preview_shows_every_class_that_appears_in_its_legend() {
    let d = tempfile::tempdir().unwrap();
    let cache = d.path().join("cache");
    convert(&common::fixture("semantickitti-tiny"), &cache);
    let png = Png::read(&cache.join("preview/00_000000_label.png"));
    let vh = view_height(64);
    assert!(png.height > vh, "a legend under the picture");
    // the classes of the filled pixels, from the cache; their colours are semantic-kitti.yaml's
    let scan = lasermix::output::cache::reader::CachedScan::at(cache.join("scans/00/000000"));
    let labels = scan.range_label().unwrap().unwrap();
    let index = scan.range_index().unwrap();
    let classes: BTreeSet<u8> = labels
        .iter()
        .zip(index.iter())
        .filter(|(_, &i)| i >= 0)
        .map(|(&c, _)| c)
        .collect();
    assert!(classes.len() >= 5, "{classes:?}");
    let map = LabelMap::semantickitti();
    let legend = png.colours(vh..png.height);
    let picture = png.colours(0..vh);
    for c in classes {
        let colour = map.class_color(c);
        assert!(picture.contains(&colour), "class {c} is in the picture");
        let name = &map.class_names[c as usize];
        assert!(
            legend.contains(&colour),
            "class {c} ({name}) colour {colour:?} is not in the legend"
        );
        assert!(
            png.legend.split("; ").any(|w| w == name),
            "class {c} ({name}) is not named in the legend: {}",
            png.legend
        );
    }
    // text: the legend holds light text pixels on its dark background
    assert!(legend.contains(&[235, 235, 235]) && legend.contains(&[40, 40, 40]));
}

/// A KITTI root with one scan: the fixture's first scan shrunk to a tenth (a room of a few metres).
fn indoor_root(d: &Path) -> std::path::PathBuf {
    let ds = lasermix::input::dataset::Dataset::open(
        &common::fixture("semantickitti-tiny"),
        &Default::default(),
    )
    .unwrap();
    let mut scan = ds.load(&ds.scans[0], Default::default()).unwrap().scan;
    for v in scan.x.iter_mut().chain(&mut scan.y).chain(&mut scan.z) {
        *v *= 0.1;
    }
    let root = d.join("indoor");
    kitti::write_bin(&root.join("sequences/00/velodyne/000000.bin"), &scan).unwrap();
    kitti::write_bin(&root.join("sequences/00/velodyne/000001.bin"), &scan).unwrap();
    root
}

/// The share of viridis' scale (0…1, by nearest of 256 samples) that the non-empty pixels of rows
/// `rows` cover between their 1st and 99th percentiles, and whether every such pixel is a viridis
/// colour (within 1 per channel).
fn viridis_spread(png: &Png, rows: std::ops::Range<usize>) -> (f64, bool) {
    let lut: Vec<[u8; 3]> = (0..256)
        .map(|i| lasermix::render::legend::viridis(i as f64 / 255.0))
        .collect();
    let mut all_viridis = true;
    let mut t: Vec<usize> = rows
        .flat_map(|y| (0..png.width).map(move |x| (x, y)))
        .map(|(x, y)| png.px(x, y))
        .filter(|p| *p != lasermix::render::EMPTY)
        .map(|p| {
            let d = |q: &[u8; 3]| {
                (0..3)
                    .map(|k| (p[k] as i32 - q[k] as i32).abs())
                    .max()
                    .unwrap()
            };
            let (i, q) = lut.iter().enumerate().min_by_key(|(_, q)| d(q)).unwrap();
            all_viridis &= d(q) <= 1;
            i
        })
        .collect();
    t.sort();
    let (lo, hi) = (t[t.len() / 100], t[t.len() * 99 / 100]);
    ((hi - lo) as f64 / 255.0, all_viridis)
}

#[test]
fn the_range_scale_fits_an_indoor_scan_and_is_drawn_in_the_legend() {
    let d = tempfile::tempdir().unwrap();
    let root = indoor_root(d.path());
    let cache = d.path().join("cache");
    convert(&root, &cache);
    let range = lasermix::output::cache::reader::CachedScan::at(cache.join("scans/00/000000"))
        .range()
        .unwrap();
    let max = range
        .index_axis(ndarray::Axis(0), 0)
        .iter()
        .copied()
        .fold(0f32, f32::max);
    assert!(max < 10.0, "an indoor scan: {max} m at most");
    let (near, far) = (
        lasermix::render::legend::viridis(1.0),
        lasermix::render::legend::viridis(0.0),
    );
    for png in [
        Png::read(&cache.join("preview/00_000000_range.png")),
        mix_cache_range_preview(d.path(), &cache),
    ] {
        let vh = view_height(64);
        assert!(png.height > vh, "a legend under the picture");
        // near pixels yellow, far ones dark purple: the colours span most of viridis
        let (spread, all_viridis) = viridis_spread(&png, 0..vh);
        assert!(all_viridis, "a pixel that is neither empty nor viridis");
        assert!(spread >= 0.6, "{spread}: the scale does not span the data");
        // empty pixels are white
        assert!(png.colours(0..vh).contains(&lasermix::render::EMPTY));
        // the bar of the scale, from yellow to dark purple, and the ticks' ranges in metres
        let bar = png.colours(vh..png.height);
        assert!(
            bar.contains(&near) && bar.contains(&far),
            "the scale's ends"
        );
        let lut: BTreeSet<[u8; 3]> = (0..=1000)
            .map(|i| lasermix::render::legend::viridis(i as f64 / 1000.0))
            .collect();
        assert!(
            bar.intersection(&lut).count() > 150,
            "a bar of the whole scale"
        );
        assert!(
            png.legend.contains(" m") && png.legend.contains("empty"),
            "{}",
            png.legend
        );
    }
}

/// Issue 25, point 8: in a label preview an empty pixel (no point) is not the black of
/// `unlabeled`: both show, in different colours, and the legend has a swatch for each.
#[test]
fn empty_pixels_and_unlabeled_points_differ_in_label_previews() {
    let d = tempfile::tempdir().unwrap();
    let root = d.path().join("root");
    common::copy_tree(&common::fixture("semantickitti-tiny"), &root);
    // a tenth of the first scan's points unlabeled
    let label = root.join("sequences/00/labels/000000.label");
    let mut raw = std::fs::read(&label).unwrap();
    for w in raw.chunks_exact_mut(4).step_by(10) {
        w.copy_from_slice(&0u32.to_le_bytes());
    }
    std::fs::write(&label, raw).unwrap();
    let cache = d.path().join("cache");
    convert(&root, &cache);
    let png = Png::read(&cache.join("preview/00_000000_label.png"));
    let scan = lasermix::output::cache::reader::CachedScan::at(cache.join("scans/00/000000"));
    let (labels, index) = (
        scan.range_label().unwrap().unwrap(),
        scan.range_index().unwrap(),
    );
    let w = index.shape()[1];
    let rows = view_height(64) / 64;
    let at = |k: usize| png.px(k % w, (k / w) * rows);
    let unlabeled = LabelMap::semantickitti().class_color(0);
    let (mut empty_seen, mut unlabeled_seen) = (false, false);
    for (k, (&i, &c)) in index.iter().zip(labels.iter()).enumerate() {
        if i < 0 {
            assert_eq!(at(k), lasermix::render::EMPTY, "empty pixel {k}");
            empty_seen = true;
        } else if c == 0 {
            assert_eq!(at(k), unlabeled, "unlabeled pixel {k}");
            unlabeled_seen = true;
        }
    }
    assert!(empty_seen && unlabeled_seen);
    assert_ne!(lasermix::render::EMPTY, unlabeled);
    let legend = png.colours(view_height(64)..png.height);
    assert!(legend.contains(&lasermix::render::EMPTY) && legend.contains(&unlabeled));
    assert!(
        png.legend.split("; ").any(|w| w == "empty") && png.legend.contains("unlabeled"),
        "{}",
        png.legend
    );
    // stats' classes.csv: class 0 (unlabeled) is the ignore class, not a static one
    let st = d.path().join("stats");
    let (code, _, err) = run(&["stats", s(&root), "--out", s(&st), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    let csv = std::fs::read_to_string(st.join("classes.csv")).unwrap();
    let row0 = csv.lines().nth(1).unwrap();
    assert!(row0.starts_with("0,unlabeled,ignore,"), "{row0}");
    assert!(
        csv.lines().any(|l| l.starts_with("9,road,static,")),
        "{csv}"
    );
    assert!(
        csv.lines().any(|l| l.starts_with("1,car,dynamic,")),
        "{csv}"
    );
}

fn mix_cache_range_preview(d: &Path, cache: &Path) -> Png {
    std::fs::write(d.join("pairs.txt"), "00/000000 00/000001\n").unwrap();
    let out = d.join("mixed");
    let (code, _, err) = run(&[
        "mix",
        "--cache",
        s(cache),
        "--pairs",
        s(&d.join("pairs.txt")),
        "--out",
        s(&out),
        "--preview",
        "1",
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    Png::read(&out.join("preview/000000_range.png"))
}

#[test]
fn source_previews_show_the_a_and_b_colours_in_their_legend() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("pairs.txt"), "00/000000 01/000001 3\n").unwrap();
    let out = d.path().join("out");
    let (code, _, err) = run(&[
        "mix",
        s(&common::fixture("semantickitti-tiny")),
        "--pairs",
        s(&d.path().join("pairs.txt")),
        "--out",
        s(&out),
        "--preview",
        "1",
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let png = Png::read(&out.join("preview/000000_source.png"));
    let vh = view_height(64);
    assert!(png.height > vh);
    let (picture, legend) = (png.colours(0..vh), png.colours(vh..png.height));
    // A orange, B blue (docs/mixing.md)
    for c in [[255, 150, 40], [60, 120, 255]] {
        assert!(picture.contains(&c) && legend.contains(&c), "{c:?}");
    }
    // the label preview of a mix has its class legend too
    let label = Png::read(&out.join("preview/000000_label.png"));
    assert!(label.height > vh);
    let legend = label.colours(vh..label.height);
    for c in label.colours(0..vh) {
        assert!(legend.contains(&c), "colour {c:?} not in the legend");
    }
}
