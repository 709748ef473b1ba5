//! Writes synthetic sequences in the real datasets' layouts: SemanticKITTI (velodyne/, labels/,
//! poses.txt, times.txt, calib.txt), ScribbleKITTI (scribbles/ with sparse labels) and nuScenes
//! (samples/LIDAR_TOP, lidarseg/, and schema-faithful v1.0-trainval JSON tables).

use super::{frame_interval, sequence_scene, synth_scan, SynthOptions};
use crate::dataset::Kind;
use crate::error::{Error, Result};
use crate::formats::{kitti, nuscenes};
use crate::rng::{Rng, Stream};
use crate::subsets;
use rayon::prelude::*;
use serde_json::json;
use std::path::Path;

/// Totals of a generated dataset.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Summary {
    pub scans: usize,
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
        crate::atomic::write(&dir.join("poses.txt"), poses.as_bytes())?;
        crate::atomic::write(&dir.join("times.txt"), times.as_bytes())?;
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
        crate::atomic::write(&dir.join("calib.txt"), calib.as_bytes())?;
    }
    Ok(summary)
}

/// The scene names a synthetic nuScenes dataset uses: mostly devkit train scenes, every fifth a
/// val scene, so that both standard subsets are present.
pub fn nuscenes_scene_names(n: usize) -> Vec<String> {
    let (train, val) = (
        subsets::nuscenes_train_scenes(),
        subsets::nuscenes_val_scenes(),
    );
    let (mut ti, mut vi) = (0, 0);
    (0..n)
        .map(|i| {
            let num = if i % 5 == 4 && vi < val.len() {
                vi += 1;
                val[vi - 1]
            } else {
                ti += 1;
                train[(ti - 1) % train.len()]
            };
            format!("scene-{num:04}")
        })
        .collect()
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
    let (mut scenes, mut samples, mut sample_data, mut lidarseg, mut ego_poses, mut logs) =
        (vec![], vec![], vec![], vec![], vec![], vec![]);
    let mut summary = Summary::default();
    for (si, name) in nuscenes_scene_names(opts.sequences).into_iter().enumerate() {
        let scene = sequence_scene(opts, si);
        let log_token = rng.token();
        let logfile = format!("n015-2018-08-{:02}-17-16-37+0800", 1 + si % 28);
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
                crate::atomic::write(&out.join(&files[f]), &nuscenes::encode_pcd_bin(&scan))?;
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
            let x = scene.ego_speed * f as f32 * 0.5;
            ego_poses.push(json!({"token": ego, "timestamp": stamps[f], "rotation": [1.0, 0.0, 0.0, 0.0], "translation": [x, 0.0, 0.0]}));
            samples.push(json!({"token": sample_tokens[f], "timestamp": stamps[f], "prev": link(&sample_tokens, f, -1), "next": link(&sample_tokens, f, 1), "scene_token": ""}));
            sample_data.push(json!({
                "token": sd_tokens[f], "sample_token": sample_tokens[f], "ego_pose_token": ego,
                "calibrated_sensor_token": calib_token, "timestamp": stamps[f], "fileformat": "pcd",
                "is_key_frame": true, "height": 0, "width": 0, "filename": files[f],
                "prev": link(&sd_tokens, f, -1), "next": link(&sd_tokens, f, 1)
            }));
            lidarseg.push(json!({"token": rng.token(), "sample_data_token": sd_tokens[f], "filename": format!("lidarseg/{version}/{}_lidarseg.bin", sd_tokens[f])}));
        }
        let scene_token = rng.token();
        for s in samples.iter_mut().rev().take(m) {
            s["scene_token"] = json!(scene_token);
        }
        logs.push(json!({"token": log_token, "logfile": logfile, "vehicle": "n015", "date_captured": "2018-08-01", "location": "singapore-onenorth"}));
        scenes.push(json!({
            "token": scene_token, "log_token": log_token, "nbr_samples": m,
            "first_sample_token": sample_tokens.first().cloned().unwrap_or_default(),
            "last_sample_token": sample_tokens.last().cloned().unwrap_or_default(),
            "name": name, "description": "lasermix synthetic street scene"
        }));
    }
    let categories: Vec<_> = crate::labels::NUSCENES_FINE
        .iter()
        .map(|(idx, name, _)| json!({"token": Rng::derive(opts.seed, Stream::SynthCategoryTokens, *idx as u64).token(), "name": name, "description": "", "index": idx}))
        .collect();
    let vdir = out.join(version);
    let tables = [
        ("scene", json!(scenes)),
        ("sample", json!(samples)),
        ("sample_data", json!(sample_data)),
        ("lidarseg", json!(lidarseg)),
        ("category", json!(categories)),
        ("ego_pose", json!(ego_poses)),
        ("log", json!(logs)),
        (
            "sensor",
            json!([{"token": sensor_token, "channel": "LIDAR_TOP", "modality": "lidar"}]),
        ),
        (
            "calibrated_sensor",
            json!([{"token": calib_token, "sensor_token": sensor_token, "translation": [0.985, 0.0, 1.84], "rotation": [std::f64::consts::FRAC_1_SQRT_2, 0.0, 0.0, -std::f64::consts::FRAC_1_SQRT_2], "camera_intrinsic": []}]),
        ),
    ];
    for (name, value) in tables {
        let bytes = serde_json::to_vec_pretty(&value).map_err(|e| Error::Json {
            path: vdir.join(name),
            message: e.to_string(),
        })?;
        crate::atomic::write(&vdir.join(format!("{name}.json")), &bytes)?;
    }
    Ok(summary)
}
