//! Previews carry a legend (issue 11, UX): label pictures show the colour of every class that
//! appears, source pictures the A and B colours, range pictures a greyscale fitted to the data
//! (its 1st–99th percentile of range), so that an indoor scan of a few metres is not one grey.

mod common;
use common::{run, s};
use lasermix::formats::kitti;
use lasermix::labels::LabelMap;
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
    let scan = lasermix::cache::reader::CachedScan {
        dir: cache.join("scans/00/000000"),
    };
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
    let ds = lasermix::dataset::Dataset::open(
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

/// The 1st and 99th percentiles of the greys of the non-black pixels in rows `rows`.
fn grey_spread(png: &Png, rows: std::ops::Range<usize>) -> (u8, u8) {
    let mut g: Vec<u8> = rows
        .flat_map(|y| (0..png.width).map(move |x| (x, y)))
        .map(|(x, y)| png.px(x, y))
        .filter(|p| p[0] > 0)
        .map(|p| p[0])
        .collect();
    g.sort();
    (g[g.len() / 100], g[g.len() * 99 / 100])
}

#[test]
fn the_range_scale_fits_an_indoor_scan_and_is_drawn_in_the_legend() {
    let d = tempfile::tempdir().unwrap();
    let root = indoor_root(d.path());
    let cache = d.path().join("cache");
    convert(&root, &cache);
    let range = lasermix::cache::reader::CachedScan {
        dir: cache.join("scans/00/000000"),
    }
    .range()
    .unwrap();
    let max = range
        .index_axis(ndarray::Axis(0), 0)
        .iter()
        .copied()
        .fold(0f32, f32::max);
    assert!(max < 10.0, "an indoor scan: {max} m at most");
    for png in [
        Png::read(&cache.join("preview/00_000000_range.png")),
        mix_cache_range_preview(d.path(), &cache),
    ] {
        let vh = view_height(64);
        assert!(png.height > vh, "a legend under the picture");
        // near pixels white, far ones dark: the greys span most of the 255…55 scale
        let (lo, hi) = grey_spread(&png, 0..vh);
        assert!(
            hi - lo >= 150,
            "greys {lo}..{hi}: the scale does not span the data"
        );
        // the bar of the scale, from white to dark grey, in the legend
        let bar = png.colours(vh..png.height);
        let greys: BTreeSet<u8> = bar
            .iter()
            .filter(|c| c[0] == c[1] && c[1] == c[2])
            .map(|c| c[0])
            .collect();
        assert!(greys.contains(&255) && greys.contains(&55), "{greys:?}");
        assert!((55..=255).filter(|g| greys.contains(g)).count() > 150);
    }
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
        if c != [0, 0, 0] {
            assert!(legend.contains(&c), "class colour {c:?} not in the legend");
        }
    }
}
