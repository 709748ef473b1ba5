//! Hot paths on one full-resolution scan (the real SemanticKITTI scan when ../shared/data is there,
//! else a synthetic 64-beam scan), single-threaded:
//! range projection, cylindrical voxelisation, and LaserMix of a pair (both outputs); and the MCAP
//! reading of `convert` on recordings of 50 and 200 messages.
//! Run: `cargo bench --bench hot_paths`; compare with `scripts/bench-reference`.

use lasermix::core::kind::Kind;
use lasermix::core::scan::Scan;
// the allocator the binary uses (see src/main.rs)
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

use std::sync::OnceLock;

fn main() {
    divan::main();
    // the recordings the MCAP benchmark wrote
    for n in MCAP_MESSAGES {
        let _ = std::fs::remove_file(mcap_path(n));
    }
}

fn scan_a() -> &'static Scan {
    static S: OnceLock<Scan> = OnceLock::new();
    S.get_or_init(|| {
        let real = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../shared/data/semantickitti/sequences/00");
        if real.is_dir() {
            let mut s =
                lasermix::input::formats::kitti::read_bin(&real.join("velodyne/000000.bin"))
                    .unwrap();
            s.labels = Some(
                lasermix::input::formats::kitti::read_label(
                    &real.join("labels/000000.label"),
                    s.len(),
                )
                .unwrap(),
            );
            s
        } else {
            let opts = lasermix::synth::SynthOptions {
                kind: Kind::SemanticKitti,
                sequences: 1,
                scans_per_sequence: 1,
                seed: 1,
                columns: None,
            };
            let scene = lasermix::synth::sequence_scene(&opts, 0);
            lasermix::synth::synth_scan(&opts, &scene, 0, 0)
        }
    })
}

/// The same scan turned 90° about z, as in scripts/bench-reference.
fn scan_b() -> &'static Scan {
    static S: OnceLock<Scan> = OnceLock::new();
    S.get_or_init(|| {
        let a = scan_a();
        let mut b = a.clone();
        b.x = a.y.iter().map(|v| -v).collect();
        b.y = a.x.clone();
        b
    })
}

/// The file the scans come from (the real scan, or the synthetic one written to a temporary file).
fn scan_file() -> &'static std::path::Path {
    static P: OnceLock<std::path::PathBuf> = OnceLock::new();
    P.get_or_init(|| {
        let real = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../shared/data/semantickitti/sequences/00/velodyne/000000.bin");
        if real.is_file() {
            return real;
        }
        let p = std::env::temp_dir().join(format!("lasermix-bench-{}.bin", std::process::id()));
        lasermix::input::formats::kitti::write_bin(&p, scan_a()).unwrap();
        p
    })
}

/// What semantic-kitti-api's `open_scan` + `do_range_projection` do: read the `.bin`, project,
/// and fill the range, xyz and remission images.
#[divan::bench]
fn read_and_range_image(bencher: divan::Bencher) {
    let spec = lasermix::input::presets::range(Kind::SemanticKitti);
    let path = scan_file();
    bencher.bench(|| {
        let scan = lasermix::input::formats::kitti::read_bin(divan::black_box(path)).unwrap();
        let img = lasermix::geometry::range_image::project(&scan, &spec);
        divan::black_box(img.channels(&scan))
    });
}

/// The memory floor of `read_and_range_image`: the same file decoded into the same four columns,
/// then the same arrays written (five planes, index image, per-point pixels and depths), each
/// byte once, by plain copies and fills: no angle, no depth, no closest point.
#[divan::bench]
fn range_image_bytes_only(bencher: divan::Bencher) {
    let spec = lasermix::input::presets::range(Kind::SemanticKitti);
    let hw = spec.height * spec.width;
    let path = scan_file();
    bencher.bench(|| {
        let scan = lasermix::input::formats::kitti::read_bin(divan::black_box(path)).unwrap();
        let mut planes: Vec<f32> = Vec::with_capacity(5 * hw);
        for col in [&scan.x, &scan.y, &scan.z, &scan.intensity] {
            planes.extend_from_slice(&col[..col.len().min(5 * hw - planes.len())]);
        }
        planes.resize(5 * hw, -1.0);
        let index: Vec<i32> = (0..hw as i32).collect();
        let pixels: Vec<[i32; 2]> = scan.x.iter().map(|v| [v.to_bits() as i32, 0]).collect();
        let depth = scan.z.clone();
        divan::black_box((planes, index, pixels, depth))
    });
}

#[divan::bench]
fn range_projection(bencher: divan::Bencher) {
    let spec = lasermix::input::presets::range(Kind::SemanticKitti);
    let scan = scan_a();
    bencher.bench(|| {
        let img = lasermix::geometry::range_image::project(divan::black_box(scan), &spec);
        divan::black_box(img.channels(scan))
    });
}

#[divan::bench]
fn cylindrical_voxels(bencher: divan::Bencher) {
    let spec = lasermix::input::presets::voxel(Kind::SemanticKitti);
    let scan = scan_a();
    let labels: Vec<u8> = vec![1; scan.len()];
    bencher.bench(|| {
        lasermix::geometry::voxel::voxelize(
            &scan.x,
            &scan.y,
            &scan.z,
            Some(&labels),
            divan::black_box(&spec),
        )
    });
}

/// The memory floor of `lasermix_pair`: two outputs of the pair's size (x, y, z, intensity and the
/// label of every point, half from each scan) written by plain copies, knowing no point's area.
#[divan::bench]
fn lasermix_pair_bytes_only(bencher: divan::Bencher) {
    let (a, b) = (scan_a(), scan_b());
    let (la, lb) = (labels_of(a), labels_of(b));
    let half = a.len() / 2;
    bencher.bench(|| {
        let output = |first: &Scan, la: &[u32], second: &Scan, lb: &[u32]| {
            let col = |p: &[f32], q: &[f32]| [&p[..half], &q[half..]].concat();
            (
                col(&first.x, &second.x),
                col(&first.y, &second.y),
                col(&first.z, &second.z),
                col(&first.intensity, &second.intensity),
                [&la[..half], &lb[half..]].concat(),
            )
        };
        let (a, b) = (divan::black_box(a), divan::black_box(b));
        (output(a, &la, b, &lb), output(b, &lb, a, &la))
    });
}

fn labels_of(s: &Scan) -> Vec<u32> {
    s.labels.clone().unwrap_or_else(|| vec![0; s.len()])
}

#[divan::bench(args = [4, 6])]
fn lasermix_pair(bencher: divan::Bencher, n: usize) {
    let (a, b) = (scan_a(), scan_b());
    bencher.bench(|| {
        let (p1, p2) = lasermix::mix::lasermix::lasermix(
            divan::black_box(a),
            divan::black_box(b),
            n,
            lasermix::geometry::areas::PitchRange::SEMANTICKITTI,
        );
        (p1.gather(a, b), p2.gather(a, b))
    });
}

/// The message counts of the MCAP benchmark.
const MCAP_MESSAGES: [usize; 2] = [50, 200];

fn mcap_path(n: usize) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("lasermix-bench-{}-{n}.mcap", std::process::id()))
}

/// An MCAP recording of `n` messages (every 6th point of the scan, ≈20k points, as a CDR
/// PointCloud2), one message per zstd chunk as recordings of full clouds are, written once.
fn mcap_recording(n: usize) -> std::path::PathBuf {
    let p = mcap_path(n);
    if !p.is_file() {
        let a = scan_a();
        let keep: Vec<usize> = (0..a.len()).step_by(6).collect();
        let sub = Scan {
            x: keep.iter().map(|&i| a.x[i]).collect(),
            y: keep.iter().map(|&i| a.y[i]).collect(),
            z: keep.iter().map(|&i| a.z[i]).collect(),
            intensity: keep.iter().map(|&i| a.intensity[i]).collect(),
            ..Default::default()
        };
        let cloud = lasermix::input::formats::pointcloud2::from_scan_xyzi(&sub, "velodyne", 0);
        let msgs: Vec<_> = (0..n)
            .map(|k| ("/points".to_string(), k as u64, cloud.clone()))
            .collect();
        lasermix::input::formats::mcap::write_chunked(
            &p,
            lasermix::input::formats::mcap::Encoding::Cdr,
            Some(::mcap::Compression::Zstd),
            Some(1),
            &msgs,
        )
        .unwrap();
    }
    p
}

/// The MCAP part of `convert` (issue 11, case 19): list a recording of `n` messages and read
/// every scan through the dataset, one after the other. Linear in `n`: 200 messages cost 4× 50.
#[divan::bench(args = MCAP_MESSAGES, sample_count = 5)]
fn mcap_list_and_read_every_scan(bencher: divan::Bencher, n: usize) {
    let path = mcap_recording(n);
    bencher.bench(|| {
        let ds = lasermix::input::dataset::Dataset::open(&path, &Default::default()).unwrap();
        ds.scans
            .iter()
            .map(|r| ds.load(r, Default::default()).unwrap().scan.len())
            .sum::<usize>()
    });
}

/// A dataset root holding the bench scan: ../shared/data's SemanticKITTI folder, else one
/// synthetic scan written to a temporary folder.
fn stats_root() -> &'static std::path::Path {
    static P: OnceLock<std::path::PathBuf> = OnceLock::new();
    P.get_or_init(|| {
        let real =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/semantickitti");
        if real.join("sequences/00/labels/000000.label").is_file() {
            return real;
        }
        let dir = std::env::temp_dir().join(format!("lasermix-bench-stats-{}", std::process::id()));
        let opts = lasermix::synth::SynthOptions {
            kind: Kind::SemanticKitti,
            sequences: 1,
            scans_per_sequence: 1,
            seed: 1,
            columns: None,
        };
        lasermix::synth::write::generate(&dir, &opts, &|| {}).unwrap();
        dir
    })
}

/// `lasermix stats` of one scan, single-threaded, from its files: read the `.bin` and `.label`,
/// project every point (semantic-kitti-api's rows and columns), count the classes per beam group
/// (M = 8) and fill the [20, 64, 2048] per-class heatmaps (allocating them included).
#[divan::bench]
fn stats_one_scan(bencher: divan::Bencher) {
    use lasermix::geometry::partition::{Partition, PartitionKind};
    let ds = lasermix::input::dataset::Dataset::open(stats_root(), &Default::default()).unwrap();
    let spec = lasermix::stats::StatsSpec {
        partition: Partition {
            kind: PartitionKind::Beam,
            areas: 8,
            azimuth_areas: 1,
            pitch: lasermix::geometry::areas::PitchRange::SEMANTICKITTI,
            radius_max: 50.0,
            seed: 0,
        },
        range: lasermix::input::presets::range(Kind::SemanticKitti),
        sweep: false,
    };
    let classes = lasermix::stats::class_meta(&ds.label_map);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let source = lasermix::stats::source::Source::Dataset {
        ds: &ds,
        load: Default::default(),
    };
    bencher.bench(|| {
        pool.install(|| {
            lasermix::stats::accumulate::run(
                &source,
                &[0],
                &spec,
                "semantickitti",
                classes.clone(),
                &|| {},
            )
        })
    });
}

/// The reading floor of `stats_one_scan`, for "is stats bound by reading the files?": the same
/// scan's `.bin` and `.label` read into memory as bytes (what `cat` does), and read as `stats`
/// reads them (`Dataset::load`: the `.bin` decoded into columns, every label checked).
#[divan::bench(args = ["bytes", "load"])]
fn stats_read_only(bencher: divan::Bencher, how: &str) {
    let ds = lasermix::input::dataset::Dataset::open(stats_root(), &Default::default()).unwrap();
    let r = &ds.scans[0];
    let label = r.labels.clone().unwrap();
    bencher.bench(|| {
        if how == "bytes" {
            let a = std::fs::read(divan::black_box(r.points_path())).unwrap();
            let b = std::fs::read(divan::black_box(&label)).unwrap();
            divan::black_box(a.len() + b.len())
        } else {
            divan::black_box(ds.load(r, Default::default()).unwrap().scan.len())
        }
    });
}
