//! `mix --cache`: the range-view forms of lasermix, lasermix-grid, cutmix and cutout, the refusals,
//! and the output read back as a cache.

mod common;
use common::{run, s};
use lasermix::mix::range::{self as rv, CachedRange};
use lasermix::output::cache::reader::{Cache, CachedScan};
use std::path::{Path, PathBuf};

const H: usize = 64;
const W: usize = 2048;

fn convert(d: &Path) -> PathBuf {
    let cache = d.join("cache");
    let (code, _, err) = run(&[
        "convert",
        s(&common::fixture("semantickitti-tiny")),
        "--out",
        s(&cache),
        "--no-voxel",
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    std::fs::write(d.join("pairs.txt"), "00/000000 01/000001 3\n").unwrap();
    cache
}

fn read(dir: PathBuf) -> CachedRange {
    rv::read(&CachedScan::at(dir)).unwrap()
}

/// Mixes the fixture pair with `extra` arguments; returns A, B, outputs 1 and 2, the record of
/// output 1 and OUT.
fn mix(
    extra: &[&str],
) -> (
    tempfile::TempDir,
    [CachedRange; 4],
    serde_json::Value,
    PathBuf,
) {
    let d = tempfile::tempdir().unwrap();
    let cache = convert(d.path());
    let out = d.path().join("out");
    let pairs = d.path().join("pairs.txt");
    let mut args = vec![
        "mix",
        "--cache",
        s(&cache),
        "--pairs",
        s(&pairs),
        "--out",
        s(&out),
        "--quiet",
    ];
    args.extend_from_slice(extra);
    let (code, _, err) = run(&args);
    assert_eq!(code, 0, "{err}");
    let imgs = [
        read(cache.join("scans/00/000000")),
        read(cache.join("scans/01/000001")),
        read(out.join("scans/000000")),
        read(out.join("scans/000001")),
    ];
    let jsonl = std::fs::read_to_string(out.join("mix.jsonl")).unwrap();
    let rec: serde_json::Value = serde_json::from_str(jsonl.lines().next().unwrap()).unwrap();
    (d, imgs, rec, out)
}

/// Pixel (row, col) of `img`: its 5 channels and its label.
fn px(img: &CachedRange, row: usize, col: usize) -> ([f32; 5], u8) {
    let p = row * W + col;
    let ch = std::array::from_fn(|c| img.range[c * H * W + p]);
    (ch, img.label.as_ref().unwrap()[p])
}

/// Every pixel of output 1 is B's where `from_b`, A's elsewhere; output 2 the complement.
fn check(imgs: &[CachedRange; 4], from_b: impl Fn(usize, usize) -> bool) {
    let [a, b, o1, o2] = imgs;
    let mut n_b = 0;
    for row in 0..H {
        for col in 0..W {
            let fb = from_b(row, col);
            n_b += fb as usize;
            let (s1, s2) = if fb { (b, a) } else { (a, b) };
            assert_eq!(
                px(o1, row, col),
                px(s1, row, col),
                "output 1 ({row}, {col})"
            );
            assert_eq!(
                px(o2, row, col),
                px(s2, row, col),
                "output 2 ({row}, {col})"
            );
        }
    }
    assert!(n_b > 0 && n_b < H * W, "both scans contribute");
}

fn rect(rec: &serde_json::Value) -> rv::Rect {
    let b = &rec["box"];
    let g = |k: &str| b[k].as_u64().unwrap() as usize;
    rv::Rect {
        row0: g("row0"),
        rows: g("rows"),
        col0: g("col0"),
        cols: g("cols"),
    }
}

#[test]
fn lasermix_takes_row_bands() {
    let (_d, imgs, rec, out) = mix(&["--preview", "1"]);
    for f in ["000000_source.png", "000000_range.png", "000001_source.png"] {
        assert!(out.join("preview").join(f).is_file(), "{f}");
    }
    assert_eq!(rec["strategy"], "lasermix-range");
    assert_eq!(rec["band_edges"], serde_json::json!([0, 21, 42, 64]));
    check(&imgs, |r, _| (21..42).contains(&r));
    // the output is a cache: the reader opens it and finds both outputs
    let c = Cache::open(&out).unwrap();
    let ids: Vec<&str> = c.manifest().scans.iter().map(|e| e.id.as_str()).collect();
    assert_eq!(ids, ["000000", "000001"]);
    assert_eq!(c.manifest().scans[1].dir, "scans/000001");
    assert!(c.params().range.is_some() && c.params().voxel.is_none());
    let back = rv::read(&c.scan("000001").unwrap()).unwrap();
    assert_eq!(back, imgs[3]);
    assert!(out.join("scans/000000/meta.json").is_file());
    assert!(out.join("scans/000000/.lasermix-scan").is_file());
}

#[test]
fn lasermix_grid_is_a_checkerboard() {
    let (_d, imgs, rec, _out) = mix(&["--strategy", "lasermix-grid", "--azimuth-areas", "4"]);
    assert_eq!(rec["strategy"], "lasermix-grid-range");
    assert_eq!(rec["azimuth_areas"], 4);
    assert_eq!(
        rec["column_edges"],
        serde_json::json!([0, 512, 1024, 1536, 2048])
    );
    let band = |r: usize| [21, 42, 64].iter().position(|&e| r < e).unwrap();
    check(&imgs, |r, c| (band(r) + c / 512) % 2 == 1);
}

#[test]
fn cutmix_pastes_a_half_box_of_b() {
    let (_d, imgs, rec, _out) = mix(&["--strategy", "cutmix", "--seed", "7"]);
    assert_eq!(rec["strategy"], "cutmix-range");
    let r = rect(&rec);
    assert_eq!((r.rows, r.cols), (H / 2, W / 2));
    assert!(r.row0 + r.rows <= H && r.col0 + r.cols <= W);
    check(&imgs, |row, col| r.contains(row, col));
}

/// Both modes record their box alike (`box` {row0, rows, col0, cols}), though each draws its own
/// (points mode CutMix's area fraction, the range view half the image): a points-mode record's
/// box is the one its B points were taken from.
#[test]
fn both_modes_record_the_cutmix_box_alike() {
    let (d, _, cached, _) = mix(&["--strategy", "cutmix", "--seed", "7"]);
    let root = common::fixture("semantickitti-tiny");
    let out = d.path().join("points");
    let pairs = d.path().join("pairs.txt");
    let args = [
        "mix",
        s(&root),
        "--pairs",
        s(&pairs),
        "--out",
        s(&out),
        "--strategy",
        "cutmix",
        "--seed",
        "7",
        "--quiet",
    ];
    let (code, _, err) = run(&args);
    assert_eq!(code, 0, "{err}");
    let jsonl = std::fs::read_to_string(out.join("mix.jsonl")).unwrap();
    let rec: serde_json::Value = serde_json::from_str(jsonl.lines().next().unwrap()).unwrap();
    let keys = |r: &serde_json::Value| -> Vec<String> {
        r["box"].as_object().unwrap().keys().cloned().collect()
    };
    assert_eq!(keys(&rec), keys(&cached), "{rec}");
    assert!(rec.get("range_box").is_none(), "{rec}");
    let r = rect(&rec);
    assert!(
        r.rows > 0 && r.row0 + r.rows <= H && r.col0 + r.cols <= W,
        "{r:?}"
    );
    // output 1 takes exactly B's points whose pixel lies in the recorded box
    let ds = lasermix::input::dataset::Dataset::open(&root, &Default::default()).unwrap();
    let b = ds.scans.iter().find(|x| x.id == rec["b"]).unwrap();
    let scan = ds.load(b, Default::default()).unwrap().scan;
    let spec = lasermix::input::presets::range(lasermix::core::kind::Kind::SemanticKitti);
    let img = lasermix::geometry::range_image::project(&scan, &spec);
    let inside = img
        .point_pixel
        .iter()
        .filter(|&&[row, col]| row >= 0 && r.contains(row as usize, col as usize))
        .count();
    assert_eq!(rec["from_b"], inside, "{rec}");
}

#[test]
fn cutout_empties_the_box_in_both() {
    let (_d, imgs, rec, _out) = mix(&["--strategy", "cutout"]);
    assert_eq!(rec["strategy"], "cutout-range");
    let r = rect(&rec);
    let [a, b, o1, o2] = &imgs;
    let ignore = 0;
    for row in 0..H {
        for col in 0..W {
            for (src, o) in [(a, o1), (b, o2)] {
                if r.contains(row, col) {
                    assert_eq!(px(o, row, col), ([-1.0; 5], ignore), "({row}, {col})");
                } else {
                    assert_eq!(px(o, row, col), px(src, row, col), "({row}, {col})");
                }
            }
        }
    }
}

#[test]
fn same_seed_same_box_other_seed_other_box() {
    let (_d1, _, r1, _) = mix(&["--strategy", "cutmix", "--seed", "3"]);
    let (_d2, _, r2, _) = mix(&["--strategy", "cutmix", "--seed", "3"]);
    assert_eq!(r1["box"], r2["box"]);
    let boxes: std::collections::HashSet<String> = (0..6)
        .map(|seed| {
            let (_d, _, r, _) = mix(&["--strategy", "cutout", "--seed", &seed.to_string()]);
            r["box"].to_string()
        })
        .collect();
    assert!(boxes.len() > 1, "{boxes:?}");
}

#[test]
fn overwrite_replaces_a_cache_output() {
    let (_d, _, _, out) = mix(&[]);
    let cache = out.parent().unwrap().join("cache");
    let pairs = out.parent().unwrap().join("pairs.txt");
    let (code, _, err) = run(&[
        "mix",
        "--cache",
        s(&cache),
        "--pairs",
        s(&pairs),
        "--out",
        s(&out),
        "--quiet",
        "--strategy",
        "cutmix",
        "--overwrite",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(Cache::open(&out).is_ok());
}

#[test]
fn refusals_exit_2_before_reading() {
    let d = tempfile::tempdir().unwrap();
    // the cache does not exist: a refusal must come before it is read
    let cache = d.path().join("no-cache");
    let out = d.path().join("out");
    let pairs = d.path().join("pairs.txt");
    std::fs::write(&pairs, "a b\n").unwrap();
    let base = [
        "mix",
        "--cache",
        s(&cache),
        "--pairs",
        s(&pairs),
        "--out",
        s(&out),
    ];
    for strategy in ["mixup", "mix3d", "polarmix"] {
        let mut args = base.to_vec();
        args.extend(["--strategy", strategy]);
        let (code, _, err) = run(&args);
        assert_eq!(code, 2, "{strategy}: {err}");
        assert!(
            err.contains(strategy) && err.contains("lasermix-grid"),
            "{err}"
        );
        assert!(err.contains("cutmix") && err.contains("cutout"), "{err}");
    }
    let root = s(d.path());
    for extra in [
        vec!["--pitch", "-25,3"],
        vec!["--pseudo-labels", root],
        vec!["--polarmix-classes", "1,2"],
        vec![root],
    ] {
        let mut args = base.to_vec();
        args.extend(extra.iter().copied());
        let (code, _, err) = run(&args);
        assert_eq!(code, 2, "{extra:?}: {err}");
        assert!(err.contains("--cache"), "{extra:?}: {err}");
    }
    assert!(!out.exists());
}

/// The file names of a scan folder.
fn names(dir: &Path) -> std::collections::BTreeSet<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect()
}

#[test]
fn outputs_have_converts_layout_with_the_filled_pixels_as_points() {
    let (_d, imgs, _rec, out) = mix(&["--strategy", "cutout"]);
    let cache = out.parent().unwrap().join("cache");
    let c = Cache::open(&out).unwrap();
    let fp = c.manifest().fingerprint.clone();
    for (k, id) in ["000000", "000001"].iter().enumerate() {
        // the same files as a scan of convert's (with --no-voxel), and complete by convert's rule
        assert_eq!(
            names(&out.join("scans").join(id)),
            names(&cache.join("scans/00/000000")),
            "output {id}"
        );
        assert!(
            lasermix::output::cache::writer::complete_folder(
                &out,
                lasermix::core::kind::Kind::NuScenes,
                id,
                c.params(),
                &fp
            )
            .is_some(),
            "output {id} is complete for the cache's parameters"
        );
        let scan = c.scan(id).unwrap();
        let index = scan.range_index().unwrap();
        let pixel = scan.point_pixel().unwrap();
        let label = scan.point_label().unwrap().unwrap();
        let img = &imgs[2 + k];
        let n = pixel.nrows();
        assert_eq!(n, rv::filled_pixels(img));
        assert_eq!(c.manifest().scans[k].points, n);
        assert_eq!(label.len(), n);
        // every point's pixel is filled and owned by it, in row-major order
        let mut last = None;
        for i in 0..n {
            let (r, col) = (pixel[[i, 0]] as usize, pixel[[i, 1]] as usize);
            assert_eq!(index[[r, col]], i as i32, "point {i}");
            assert!(img.range[r * W + col] >= 0.0);
            assert_eq!(label[i], img.label.as_ref().unwrap()[r * W + col]);
            assert!(last < Some(r * W + col), "row-major order");
            last = Some(r * W + col);
        }
        // and every other pixel is empty
        let owned = index.iter().filter(|&&v| v >= 0).count();
        assert_eq!(owned, n);
    }
}

/// A damaged cached array is named, not mixed into the output: a `range_label.npy` holding class
/// 250 (the cache has 19 classes) fails its pair naming that file (before, the 250s were copied
/// into OUT, whose readers then refused it), and a `range.npy` of another size than the cache's
/// images fails naming `range.npy` (before, `range_label.npy` was blamed).
#[test]
fn damaged_cached_arrays_fail_their_pair_naming_the_file() {
    let d = tempfile::tempdir().unwrap();
    let cache = convert(d.path());
    let scan = cache.join("scans/01/000001");
    let npy_data = |b: &[u8]| 10 + u16::from_le_bytes([b[8], b[9]]) as usize;
    let pairs = d.path().join("pairs.txt");
    let run_mix = |out: &str| {
        run(&[
            "mix",
            "--cache",
            s(&cache),
            "--pairs",
            s(&pairs),
            "--out",
            s(&d.path().join(out)),
            "--quiet",
        ])
    };
    let label = scan.join("range_label.npy");
    let good = std::fs::read(&label).unwrap();
    let mut bad = good.clone();
    let at = npy_data(&bad);
    bad[at + 5] = 250;
    std::fs::write(&label, &bad).unwrap();
    let (code, _, err) = run_mix("out-label");
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("range_label.npy") && err.contains("class index 250 is not a class"),
        "{err}"
    );
    std::fs::write(&label, &good).unwrap();
    // range.npy's header with H and W swapped: the same bytes, another shape
    let range = scan.join("range.npy");
    let mut b = std::fs::read(&range).unwrap();
    let (from, to) = (format!("(5, {H}, {W})"), format!("(5, {W}, {H})"));
    let at = b
        .windows(from.len())
        .position(|w| w == from.as_bytes())
        .expect("the shape in the header");
    b[at..at + to.len()].copy_from_slice(to.as_bytes());
    std::fs::write(&range, &b).unwrap();
    let (code, _, err) = run_mix("out-range");
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("range.npy: an image of 2048x64, but the cache's range images are 64x2048"),
        "{err}"
    );
}

/// A synthetic nuScenes dataset of `scenes` × `scans`, a folder, and the dataset's range-image
/// cache in it.
fn nuscenes_cache(scenes: usize, scans: usize) -> (tempfile::TempDir, tempfile::TempDir, PathBuf) {
    let nus = common::synth(lasermix::core::kind::Kind::NuScenes, scenes, scans, None, 5);
    let d = tempfile::tempdir().unwrap();
    let cache = d.path().join("cache");
    let args = [
        "convert",
        s(nus.path()),
        "--out",
        s(&cache),
        "--no-voxel",
        "--quiet",
    ];
    let (code, _, err) = run(&args);
    assert_eq!(code, 0, "{err}");
    (nus, d, cache)
}

/// `split --format F` of the synthetic nuScenes dataset `root`, 50 % labeled, into `dir`.
fn nuscenes_lists(root: &Path, dir: &Path, format: &str) -> (PathBuf, PathBuf) {
    let (code, _, err) = run(&[
        "split",
        "uniform",
        s(root),
        "--out",
        s(dir),
        "--ratios",
        "50",
        "--subset",
        "all",
        "--format",
        format,
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    (
        dir.join("nuscenes_50pct.txt"),
        dir.join("nuscenes_50pct_unlabeled.txt"),
    )
}

/// `mix --cache CACHE --labeled L --unlabeled U --out OUT`: exit code, stderr, and the (a, b)
/// of each mix.jsonl line.
fn mix_lists(
    cache: &Path,
    lists: &(PathBuf, PathBuf),
    out: &Path,
) -> (i32, String, Vec<(String, String)>) {
    let (code, _, err) = run(&[
        "mix",
        "--cache",
        s(cache),
        "--labeled",
        s(&lists.0),
        "--unlabeled",
        s(&lists.1),
        "--out",
        s(out),
        "--quiet",
        "--first-only",
    ]);
    let pairs = std::fs::read_to_string(out.join("mix.jsonl"))
        .unwrap_or_default()
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            (
                v["a"].as_str().unwrap().to_string(),
                v["b"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    (code, err, pairs)
}

/// LaserMix's nuScenes split lists name scans by *sample* token, and a cache's scans are its
/// sample_data tokens: the cache records each scan's sample token (the dataset's sample_data
/// table), so that `mix --cache` takes those lists as points mode does, and draws the same pairs
/// as from lists of scan ids.
#[test]
fn a_nuscenes_cache_takes_lists_of_sample_tokens() {
    let (nus, d, cache) = nuscenes_cache(2, 4);
    let tokens = nuscenes_lists(nus.path(), &d.path().join("tokens"), "lasermix");
    let ids = nuscenes_lists(nus.path(), &d.path().join("ids"), "ids");
    let infos = d.path().join("infos");
    let _ = nuscenes_lists(nus.path(), &infos, "mmdet3d");
    // mmdet3d's info pickles, as `split --format mmdet3d` writes them, in both modes
    let pkl = (
        infos.join("nuscenes_infos_train.50.pkl"),
        infos.join("nuscenes_infos_train.50-unlabeled.pkl"),
    );
    // the token lists hold no scan id: they are found by sample token or not at all
    let c = Cache::open(&cache).unwrap();
    let first = std::fs::read_to_string(&tokens.0).unwrap();
    let first = first.lines().next().unwrap();
    assert!(c.entry(first).is_none());
    assert!(c
        .find(&lasermix::input::lists::parse_line(first))
        .is_some_and(|e| e.sample_token.as_deref() == Some(first)));

    let (code, err, by_token) = mix_lists(&cache, &tokens, &d.path().join("by-token"));
    assert_eq!(code, 0, "{err}");
    let (code, err, by_id) = mix_lists(&cache, &ids, &d.path().join("by-id"));
    assert_eq!(code, 0, "{err}");
    assert_eq!(by_token.len(), 4);
    assert_eq!(
        by_token, by_id,
        "the records name the scans by id, whichever list named them"
    );
    let (code, err, by_pkl) = mix_lists(&cache, &pkl, &d.path().join("by-pkl"));
    assert_eq!(code, 0, "{err}");
    assert_eq!(by_pkl, by_id);
    let points = d.path().join("points-pkl");
    let (code, _, err) = run(&[
        "mix",
        s(nus.path()),
        "--labeled",
        s(&pkl.0),
        "--unlabeled",
        s(&pkl.1),
        "--out",
        s(&points),
        "--quiet",
        "--first-only",
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(records(&points), by_id);

    // a cache of an older lasermix recorded no sample tokens: the refusal says to convert again,
    // and that run (every scan skipped as complete) records them
    let path = cache.join("manifest.json");
    let mut m: serde_json::Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    for e in m["scans"].as_array_mut().unwrap() {
        e.as_object_mut().unwrap().remove("sample_token");
    }
    std::fs::write(&path, serde_json::to_vec_pretty(&m).unwrap()).unwrap();
    let (code, err, _) = mix_lists(&cache, &tokens, &d.path().join("old"));
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("records no nuScenes sample tokens") && err.contains("lasermix convert"),
        "{err}"
    );
    let (code, out, err) = run(&[
        "convert",
        s(nus.path()),
        "--out",
        s(&cache),
        "--no-voxel",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("\"skipped\":8") || out.contains("\"skipped\": 8"),
        "{out}"
    );
    let (code, err, again) = mix_lists(&cache, &tokens, &d.path().join("again"));
    assert_eq!(code, 0, "{err}");
    assert_eq!(again, by_id);
}

/// The (a, b) of each line of OUT/mix.jsonl.
fn records(out: &Path) -> Vec<(String, String)> {
    std::fs::read_to_string(out.join("mix.jsonl"))
        .unwrap()
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            (
                v["a"].as_str().unwrap().into(),
                v["b"].as_str().unwrap().into(),
            )
        })
        .collect()
}

/// A pairs file may name nuScenes scans by their `.pcd.bin` (a `samples/LIDAR_TOP/…` path, as
/// the devkit's tables and mmdet3d's infos give it, or the bare file name): points and cache
/// mode find them, and record the scans' ids.
#[test]
fn nuscenes_pairs_may_name_scans_by_their_files() {
    let (nus, d, cache) = nuscenes_cache(1, 3);
    let c = Cache::open(&cache).unwrap();
    let file = |k: usize| {
        let src = &c.manifest().scans[k].sources[0];
        Path::new(src)
            .file_name()
            .unwrap()
            .to_str()
            .unwrap()
            .to_string()
    };
    let id = |k: usize| c.manifest().scans[k].id.clone();
    let pairs = d.path().join("pairs.txt");
    std::fs::write(
        &pairs,
        format!(
            "samples/LIDAR_TOP/{} {} 3\n{} ./samples/LIDAR_TOP/{}\n",
            file(0),
            file(1),
            file(2),
            file(0)
        ),
    )
    .unwrap();
    let want = vec![(id(0), id(1)), (id(2), id(0))];
    for (mode, input) in [
        ("points", vec![s(nus.path())]),
        ("cache", vec!["--cache", s(&cache)]),
    ] {
        let out = d.path().join(format!("out-{mode}"));
        let mut args = vec!["mix"];
        args.extend(input);
        args.extend([
            "--pairs",
            s(&pairs),
            "--out",
            s(&out),
            "--quiet",
            "--first-only",
        ]);
        let (code, _, err) = run(&args);
        assert_eq!(code, 0, "{mode}: {err}");
        assert_eq!(records(&out), want, "{mode}");
    }
    // a name that is no scan's is still refused, naming the pair
    std::fs::write(&pairs, format!("{} nothing.pcd.bin\n", file(0))).unwrap();
    let out = d.path().join("missing");
    let (code, _, err) = run(&[
        "mix",
        s(nus.path()),
        "--pairs",
        s(&pairs),
        "--out",
        s(&out),
        "--quiet",
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("pair 0") && err.contains("nothing.pcd.bin"),
        "{err}"
    );
}

/// A cache scan whose folder is unfinished (no `meta.json`: a conversion stopped while writing
/// it, or a file removed since) is no input: its pair fails (exit 1) naming it, and stats fails
/// the scan, where both used to read its arrays as if complete.
#[test]
fn an_unfinished_cache_scan_fails_its_pair_and_its_stats() {
    let d = tempfile::tempdir().unwrap();
    let cache = convert(d.path());
    std::fs::remove_file(cache.join("scans/01/000001/meta.json")).unwrap();
    let out = d.path().join("out");
    let (code, _, err) = run(&[
        "mix",
        "--cache",
        s(&cache),
        "--pairs",
        s(&d.path().join("pairs.txt")),
        "--out",
        s(&out),
        "--quiet",
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("pair 0") && err.contains("scans/01/000001") && err.contains("unfinished"),
        "{err}"
    );
    let (code, _, err) = run(&[
        "stats",
        s(&cache),
        "--out",
        s(&d.path().join("stats")),
        "--quiet",
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("scan 01/000001") && err.contains("unfinished"),
        "{err}"
    );
}
