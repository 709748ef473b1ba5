//! Writes synthetic sequences in the real datasets' layouts: SemanticKITTI (velodyne/, labels/,
//! poses.txt, times.txt, calib.txt), ScribbleKITTI (scribbles/ with sparse labels) and nuScenes
//! (samples/LIDAR_TOP, lidarseg/, maps/ and every v1.0-trainval JSON table the official devkit
//! loads, with consistent poses: tests/devkit.rs opens it with the devkit).

use super::{frame_interval, sequence_scene, synth_scan, SynthOptions};
use crate::core::error::{Error, Result};
use crate::core::kind::Kind;
use crate::core::rng::{Rng, Stream};
use crate::input::formats::{kitti, nuscenes};
use crate::input::subsets;
use rayon::prelude::*;
use serde_json::json;
use std::path::Path;

/// Totals of a generated dataset.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Summary {
    /// the scans written
    pub scans: usize,
    /// the points of all scans written, missing returns at the origin included
    pub points: u64,
}

/// Generates the dataset of `opts` under `out`; `progress` is called once per scan written.
pub fn generate(out: &Path, opts: &SynthOptions, progress: &(dyn Fn() + Sync)) -> Result<Summary> {
    match opts.kind {
        Kind::NuScenes => write_nuscenes(out, opts, progress),
        Kind::SemanticKitti | Kind::ScribbleKitti => write_kitti(out, opts, progress),
        Kind::Mcap => Err(Error::Unsupported {
            what: "synthetic datasets",
            dataset: opts.kind,
            supported: "the semantickitti, scribblekitti and nuscenes layouts",
        }),
    }
}

fn write_kitti(out: &Path, opts: &SynthOptions, progress: &(dyn Fn() + Sync)) -> Result<Summary> {
    let mut summary = Summary::default();
    for seq in 0..opts.sequences {
        let scene = sequence_scene(opts, seq);
        let dir = out.join("sequences").join(format!("{seq:02}"));
        let points: Result<Vec<usize>> = (0..opts.scans_per_sequence)
            .into_par_iter()
            .map(|f| {
                let scan = synth_scan(opts, &scene, seq, f);
                kitti::write_bin(&dir.join("velodyne").join(format!("{f:06}.bin")), &scan)?;
                let labels = scan.labels.as_deref().unwrap_or_default();
                if opts.kind == Kind::ScribbleKitti {
                    // scribbles: short strokes along the beams; everything else is 0 ("no scribble")
                    let sparse: Vec<u32> = labels
                        .iter()
                        .enumerate()
                        .map(|(i, &l)| if (i / 24) % 9 == 0 { l & 0xFFFF } else { 0 })
                        .collect();
                    kitti::write_label(
                        &dir.join("scribbles").join(format!("{f:06}.label")),
                        &sparse,
                    )?;
                } else {
                    kitti::write_label(&dir.join("labels").join(format!("{f:06}.label")), labels)?;
                }
                progress();
                Ok(scan.len())
            })
            .collect();
        let points = points?;
        summary.scans += points.len();
        summary.points += points.iter().map(|&p| p as u64).sum::<u64>();
        let dt = frame_interval(opts.kind);
        let mut poses = String::new();
        let mut times = String::new();
        for f in 0..opts.scans_per_sequence {
            let t = f as f32 * dt;
            // camera frame: z forward; the ego drives straight along the street
            poses.push_str(&format!(
                "1 0 0 0 0 1 0 0 0 0 1 {:.6}\n",
                scene.ego_speed * t
            ));
            times.push_str(&format!("{:e}\n", t));
        }
        crate::core::atomic::write(&dir.join("poses.txt"), poses.as_bytes())?;
        crate::core::atomic::write(&dir.join("times.txt"), times.as_bytes())?;
        let p = "7.188560e+02 0.000000e+00 6.071928e+02 {tx} 0.000000e+00 7.188560e+02 1.852157e+02 0.000000e+00 0.000000e+00 0.000000e+00 1.000000e+00 0.000000e+00";
        let mut calib = String::new();
        for (i, tx) in [
            "0.000000e+00",
            "-3.861448e+02",
            "4.538225e+01",
            "-3.372877e+02",
        ]
        .iter()
        .enumerate()
        {
            calib.push_str(&format!("P{i}: {}\n", p.replace("{tx}", tx)));
        }
        calib.push_str("Tr: 0 -1 0 0 0 0 -1 0 1 0 0 0\n");
        crate::core::atomic::write(&dir.join("calib.txt"), calib.as_bytes())?;
    }
    Ok(summary)
}

/// The scene names of a synthetic nuScenes dataset, unique for any count: first the devkit's 850
/// trainval scenes (train scenes, every fifth a val one, so that both standard subsets are
/// present; `info` and `split` read the subset back from the name), then numbers above the
/// devkit's highest scene (scene-1111, scene-1112, …), which are in no devkit split (`other`).
pub fn nuscenes_scene_names(n: usize) -> Vec<String> {
    let (train, val) = (
        subsets::nuscenes_train_scenes(),
        subsets::nuscenes_val_scenes(),
    );
    let mut extra = (train.iter().chain(&val).copied().max().unwrap_or(0) + 1..)
        .map(|num| format!("scene-{num:04}"))
        .filter(|name| subsets::nuscenes_subset(name, false) == subsets::Subset::Other);
    let (mut ti, mut vi) = (0, 0);
    (0..n)
        .map(|i| {
            let num = if (i % 5 == 4 || ti == train.len()) && vi < val.len() {
                vi += 1;
                val[vi - 1]
            } else if ti < train.len() {
                ti += 1;
                train[ti - 1]
            } else {
                return extra.next().unwrap_or_default();
            };
            format!("scene-{num:04}")
        })
        .collect()
}

/// nuScenes' map resolution (metres per pixel), which the devkit's `MapMask` takes as native.
const MAP_RESOLUTION: f64 = 0.1;
/// Where a scene's street frame (x along the street, y = 0 its centre line) lies in the global
/// map frame, whose origin is the map image's bottom-left corner: every scene is a street along
/// global x at y = MAP_ORIGIN[1], its x = −100 m start at global x = 10 m.
const MAP_ORIGIN: [f64; 2] = [110.0, 30.0];
/// Height of the map image in metres: the street's full width, y in ±30 m.
const MAP_HEIGHT_M: f64 = 60.0;
/// The lidar's mounting on the ego vehicle (nuScenes' LIDAR_TOP lever arm ahead of the ego
/// origin). The synthetic point clouds are in a frame with x along the street, so the mounting
/// rotation is the identity: ego pose ∘ calibration ∘ point is where the scene had the point.
const LIDAR_X: f64 = 0.985;

/// The semantic prior map of `nuscenes_map` (the devkit's `MapMask`: 255 on the driveable surface
/// and the sidewalks, 0 elsewhere), for streets whose ego path ends at street x = `ego_x_max`.
fn write_map_mask(path: &Path, ego_x_max: f64) -> Result<()> {
    let width = ((MAP_ORIGIN[0] + ego_x_max + 150.0) / MAP_RESOLUTION).ceil() as usize;
    let height = (MAP_HEIGHT_M / MAP_RESOLUTION).round() as usize;
    crate::render::write_gray_rows(path, width, height, |row, pixels| {
        // row 0 is the top of the image: global y = (height − row − ½) · resolution
        let y = (height - row) as f64 * MAP_RESOLUTION - MAP_RESOLUTION / 2.0 - MAP_ORIGIN[1];
        let on = !matches!(
            super::scene::ground_material(y as f32),
            super::scene::Material::Terrain
        );
        pixels.fill(if on { 255 } else { 0 });
    })
}

fn write_nuscenes(
    out: &Path,
    opts: &SynthOptions,
    progress: &(dyn Fn() + Sync),
) -> Result<Summary> {
    let version = "v1.0-trainval";
    let mut rng = Rng::derive(opts.seed, Stream::SynthTableTokens, 0);
    let sensor_token = rng.token();
    let calib_token = rng.token();
    let map_token = Rng::derive(opts.seed, Stream::SynthTableTokens, 1).token();
    let location = "singapore-onenorth";
    let (mut scenes, mut samples, mut sample_data, mut lidarseg, mut ego_poses, mut logs) =
        (vec![], vec![], vec![], vec![], vec![], vec![]);
    let mut summary = Summary::default();
    let mut ego_x_max = 0.0f64;
    for (si, name) in nuscenes_scene_names(opts.sequences).into_iter().enumerate() {
        let scene = sequence_scene(opts, si);
        let log_token = rng.token();
        let date = format!("2018-08-{:02}", 1 + si % 28);
        let logfile = format!("n015-{date}-17-16-37+0800");
        let m = opts.scans_per_sequence;
        let sample_tokens: Vec<String> = (0..m).map(|_| rng.token()).collect();
        let sd_tokens: Vec<String> = (0..m).map(|_| rng.token()).collect();
        let base = 1_533_201_470_000_000i64 + si as i64 * 100_000_000;
        let stamps: Vec<i64> = (0..m).map(|f| base + f as i64 * 500_000).collect();
        let files: Vec<String> = stamps
            .iter()
            .map(|ts| format!("samples/LIDAR_TOP/{logfile}__LIDAR_TOP__{ts}.pcd.bin"))
            .collect();
        let points: Result<Vec<usize>> = (0..m)
            .into_par_iter()
            .map(|f| {
                let scan = synth_scan(opts, &scene, si, f);
                crate::core::atomic::write(&out.join(&files[f]), &nuscenes::encode_pcd_bin(&scan))?;
                let seg = out
                    .join("lidarseg")
                    .join(version)
                    .join(format!("{}_lidarseg.bin", sd_tokens[f]));
                nuscenes::write_lidarseg(&seg, scan.labels.as_deref().unwrap_or_default())?;
                progress();
                Ok(scan.len())
            })
            .collect();
        let points = points?;
        summary.scans += m;
        summary.points += points.iter().map(|&p| p as u64).sum::<u64>();
        let link = |v: &[String], i: usize, d: isize| {
            let j = i as isize + d;
            if j < 0 || j as usize >= v.len() {
                String::new()
            } else {
                v[j as usize].clone()
            }
        };
        for f in 0..m {
            let ego = rng.token();
            // the lidar is where synth_scan casts from: street (ego_speed · t, EGO_Y)
            let x = f64::from(scene.ego_speed * f as f32 * frame_interval(opts.kind));
            ego_x_max = ego_x_max.max(x);
            let translation = [
                MAP_ORIGIN[0] + x - LIDAR_X,
                MAP_ORIGIN[1] + f64::from(super::scene::EGO_Y),
                0.0,
            ];
            ego_poses.push(json!({"token": ego, "timestamp": stamps[f], "rotation": [1.0, 0.0, 0.0, 0.0], "translation": translation}));
            samples.push(json!({"token": sample_tokens[f], "timestamp": stamps[f], "prev": link(&sample_tokens, f, -1), "next": link(&sample_tokens, f, 1), "scene_token": ""}));
            sample_data.push(json!({
                "token": sd_tokens[f], "sample_token": sample_tokens[f], "ego_pose_token": ego,
                "calibrated_sensor_token": calib_token, "timestamp": stamps[f], "fileformat": "pcd",
                "is_key_frame": true, "height": 0, "width": 0, "filename": files[f],
                "prev": link(&sd_tokens, f, -1), "next": link(&sd_tokens, f, 1)
            }));
            // nuScenes-lidarseg: a lidarseg record's token is its sample_data token (the devkit
            // looks labels up with nusc.get('lidarseg', sample_data_token))
            lidarseg.push(json!({"token": sd_tokens[f], "sample_data_token": sd_tokens[f], "filename": format!("lidarseg/{version}/{}_lidarseg.bin", sd_tokens[f])}));
        }
        let scene_token = rng.token();
        for s in samples.iter_mut().rev().take(m) {
            s["scene_token"] = json!(scene_token);
        }
        logs.push(json!({"token": log_token, "logfile": logfile, "vehicle": "n015", "date_captured": date, "location": location}));
        scenes.push(json!({
            "token": scene_token, "log_token": log_token, "nbr_samples": m,
            "first_sample_token": sample_tokens.first().cloned().unwrap_or_default(),
            "last_sample_token": sample_tokens.last().cloned().unwrap_or_default(),
            "name": name, "description": "lasermix synthetic street scene"
        }));
    }
    let map_file = format!("maps/{map_token}.png");
    write_map_mask(&out.join(&map_file), ego_x_max)?;
    let log_tokens: Vec<_> = logs.iter().map(|l| l["token"].clone()).collect();
    let categories: Vec<_> = crate::input::labels::NUSCENES_FINE
        .iter()
        .map(|(idx, name, _)| json!({"token": Rng::derive(opts.seed, Stream::SynthCategoryTokens, *idx as u64).token(), "name": name, "description": "", "index": idx}))
        .collect();
    let height = f64::from(super::lidar::Sensor::hdl32().height);
    let vdir = out.join(version);
    // every table NuScenes(version, dataroot) loads; those of 3D boxes (instances, annotations,
    // their attributes and visibilities) are empty: synth makes no boxes
    let tables = [
        ("scene", json!(scenes)),
        ("sample", json!(samples)),
        ("sample_data", json!(sample_data)),
        ("lidarseg", json!(lidarseg)),
        ("category", json!(categories)),
        ("ego_pose", json!(ego_poses)),
        ("log", json!(logs)),
        (
            "map",
            json!([{"token": map_token, "category": "semantic_prior", "filename": map_file, "log_tokens": log_tokens}]),
        ),
        (
            "sensor",
            json!([{"token": sensor_token, "channel": "LIDAR_TOP", "modality": "lidar"}]),
        ),
        (
            "calibrated_sensor",
            json!([{"token": calib_token, "sensor_token": sensor_token, "translation": [LIDAR_X, 0.0, height], "rotation": [1.0, 0.0, 0.0, 0.0], "camera_intrinsic": []}]),
        ),
        ("attribute", json!([])),
        ("visibility", json!([])),
        ("instance", json!([])),
        ("sample_annotation", json!([])),
    ];
    for (name, value) in tables {
        let bytes = serde_json::to_vec_pretty(&value).map_err(|e| Error::Json {
            path: vdir.join(name),
            message: e.to_string(),
        })?;
        crate::core::atomic::write(&vdir.join(format!("{name}.json")), &bytes)?;
    }
    Ok(summary)
}
