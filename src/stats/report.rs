//! The text outputs of a [`Summary`]: `stats.json` (and reading it back for `stats merge`),
//! `classes.csv`, `entropy.csv` and `stats.md`, the paper's table. Every number is derived from
//! the integer tables in one fixed order, so equal tables give equal bytes.

use super::entropy::{entropies, Entropies};
use super::{ClassMeta, PartitionRecord, Summary, SweepCounts};
use crate::core::error::{Error, Result};
use crate::geometry::partition::{PartitionKind, MAX_AREAS};
use std::path::Path;

#[derive(serde::Serialize, serde::Deserialize)]
struct ClassJson {
    index: usize,
    name: String,
    #[serde(rename = "type")]
    kind: String,
    color: [u8; 3],
    points: u64,
    #[serde(default)]
    proportion: f64,
    #[serde(default)]
    distribution: Vec<f64>,
}

#[derive(serde::Serialize)]
struct AreaJson {
    index: usize,
    name: String,
    points: u64,
    labeled_points: u64,
    /// the area's share of all points
    density: f64,
    /// classes 1…C, shares of the area's labeled points
    composition: Vec<f64>,
}

#[derive(serde::Serialize, serde::Deserialize)]
struct SweepJson {
    kind: PartitionKind,
    areas: usize,
    azimuth_areas: Option<usize>,
    /// null where no point is labeled: the entropies are undefined
    #[serde(default)]
    h_y_given_a: Option<f64>,
    #[serde(default)]
    mutual_information: Option<f64>,
    counts: Vec<Vec<u64>>,
}

#[derive(serde::Serialize)]
struct HeatJson {
    file: &'static str,
    dtype: &'static str,
    shape: [usize; 3],
}

#[derive(serde::Serialize)]
struct StatsOut<'a> {
    dataset: &'a str,
    scans: u64,
    labeled_scans: u64,
    points: u64,
    labeled_points: u64,
    failed: &'a [String],
    #[serde(skip_serializing_if = "<[String]>::is_empty")]
    lost: &'a [String],
    #[serde(skip_serializing_if = "Option::is_none")]
    note: Option<&'static str>,
    partition: &'a PartitionRecord,
    ignore: ClassJson,
    classes: Vec<ClassJson>,
    areas: Vec<AreaJson>,
    counts: Vec<Vec<u64>>,
    heatmaps: HeatJson,
    entropy: Option<Entropies>,
    #[serde(skip_serializing_if = "Option::is_none")]
    sweep: Option<Vec<SweepJson>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    shard: Option<crate::output::shard::ShardRecord>,
}

#[derive(serde::Deserialize)]
struct StatsIn {
    dataset: String,
    scans: u64,
    labeled_scans: u64,
    points: u64,
    failed: Vec<String>,
    #[serde(default)]
    lost: Vec<String>,
    partition: PartitionRecord,
    ignore: ClassJson,
    classes: Vec<ClassJson>,
    counts: Vec<Vec<u64>>,
    sweep: Option<Vec<SweepJson>>,
    #[serde(default)]
    shard: Option<crate::output::shard::ShardRecord>,
}

/// Said in `stats.json` and `stats.md` when no point had a label.
pub const UNLABELED_NOTE: &str =
    "no labeled points: points per area (density) and heatmaps of all points only; class shares and entropies are not defined";

fn share(a: u64, b: u64) -> f64 {
    if b == 0 {
        0.0
    } else {
        a as f64 / b as f64
    }
}

/// The name of area `a` (0-based): a1, a2, …
pub fn area_name(a: usize) -> String {
    format!("a{}", a + 1)
}

/// Class `c`'s distribution over the areas: its row normalised.
pub fn distribution(s: &Summary, c: usize) -> Vec<f64> {
    let total = s.counts.class_total(c);
    (0..s.counts.areas)
        .map(|a| share(s.counts.get(c, a), total))
        .collect()
}

fn class_json(s: &Summary, c: usize, labeled: u64) -> ClassJson {
    let m = &s.classes[c];
    let points = s.counts.class_total(c);
    ClassJson {
        index: c,
        name: m.name.clone(),
        kind: m.kind.clone(),
        color: m.color,
        points,
        proportion: if c == 0 { 0.0 } else { share(points, labeled) },
        distribution: distribution(s, c),
    }
}

/// `stats.json`, pretty-printed.
pub fn stats_json(s: &Summary) -> String {
    let labeled = s.labeled_points();
    let n = &s.counts;
    let areas = (0..n.areas)
        .map(|a| {
            let lab = n.area_total(a, true);
            AreaJson {
                index: a,
                name: area_name(a),
                points: n.area_total(a, false),
                labeled_points: lab,
                density: share(n.area_total(a, false), s.points),
                composition: (1..n.classes).map(|c| share(n.get(c, a), lab)).collect(),
            }
        })
        .collect();
    let out = StatsOut {
        dataset: &s.dataset,
        scans: s.scans,
        labeled_scans: s.labeled_scans,
        points: s.points,
        labeled_points: labeled,
        failed: &s.failed,
        lost: &s.lost,
        note: (labeled == 0).then_some(UNLABELED_NOTE),
        partition: &s.partition,
        ignore: class_json(s, 0, labeled),
        classes: (1..n.classes).map(|c| class_json(s, c, labeled)).collect(),
        areas,
        counts: n.rows(),
        heatmaps: HeatJson {
            file: "heatmaps.npy",
            dtype: "uint32",
            shape: [n.classes, s.height, s.width],
        },
        entropy: (labeled > 0).then(|| entropies(n)),
        sweep: (!s.sweep.is_empty()).then(|| {
            super::sweep::ranked(&s.sweep)
                .into_iter()
                .map(|(e, h)| SweepJson {
                    kind: e.kind,
                    areas: e.areas,
                    azimuth_areas: e.azimuth_areas,
                    h_y_given_a: (labeled > 0).then_some(h.h_y_given_a),
                    mutual_information: (labeled > 0).then_some(h.mutual_information),
                    counts: e.counts.rows(),
                })
                .collect()
        }),
        shard: s.shard,
    };
    let mut text = serde_json::to_string_pretty(&out).expect("stats serialize");
    text.push('\n');
    text
}

fn table(rows: Vec<Vec<u64>>, areas: usize, path: &Path) -> Result<super::counts::Counts> {
    let classes = rows.len();
    if rows.iter().any(|r| r.len() != areas) {
        return Err(Error::invalid(
            path,
            format!("a counts row does not have {areas} areas"),
        ));
    }
    Ok(super::counts::Counts {
        classes,
        areas,
        data: rows.into_iter().flatten().collect(),
    })
}

/// Reads a `stats.json` back into a summary (heatmaps empty; [`super::write::read`] adds them).
pub fn parse_stats_json(path: &Path, text: &str) -> Result<Summary> {
    let v: StatsIn = serde_json::from_str(text)
        .map_err(|e| Error::invalid(path, format!("not a lasermix stats.json: {e}")))?;
    // a file's numbers within the limits the command line has, before anything is sized by them
    let areas = areas_within_limits(
        path,
        v.partition.kind,
        v.partition.areas,
        v.partition.azimuth_areas,
    )?;
    let r = v.partition.range;
    crate::core::limits::check_range(r.height, r.width, crate::core::limits::DEFAULT_SCAN_BYTES)
        .map_err(|e| Error::invalid(path, format!("partition.range: {e}")))?;
    let counts = table(v.counts, areas, path)?;
    let counted = counts
        .data
        .iter()
        .try_fold(0u64, |a, &b| a.checked_add(b))
        .ok_or_else(|| Error::invalid(path, "its counts add up past 2^64 − 1"))?;
    if counted != v.points || v.labeled_scans > v.scans {
        return Err(Error::invalid(
            path,
            format!(
                "its counts add up to {counted} points, and it says {} points ({} labeled scans of {}): not the record of a stats run",
                v.points, v.labeled_scans, v.scans
            ),
        ));
    }
    let mut classes = vec![ClassMeta {
        name: v.ignore.name,
        kind: v.ignore.kind,
        color: v.ignore.color,
    }];
    for (k, c) in v.classes.into_iter().enumerate() {
        if c.index != k + 1 {
            return Err(Error::invalid(
                path,
                "classes are not listed 1, 2, … in order",
            ));
        }
        classes.push(ClassMeta {
            name: c.name,
            kind: c.kind,
            color: c.color,
        });
    }
    if classes.len() != counts.classes {
        return Err(Error::invalid(
            path,
            "the counts do not have one row per class",
        ));
    }
    let mut sweep = Vec::new();
    for e in v.sweep.unwrap_or_default() {
        let n = areas_within_limits(path, e.kind, e.areas, e.azimuth_areas)?;
        sweep.push(SweepCounts {
            kind: e.kind,
            areas: e.areas,
            azimuth_areas: e.azimuth_areas,
            counts: table(e.counts, n, path)?,
        });
    }
    // back into the sweep's canonical order (the file lists it ranked)
    sweep.sort_by_key(|e| {
        let kind = PartitionKind::ALL.iter().position(|k| *k == e.kind);
        (kind, e.azimuth_areas.unwrap_or(0), e.areas)
    });
    let (height, width) = (v.partition.range.height, v.partition.range.width);
    Ok(Summary {
        dataset: v.dataset,
        classes,
        partition: v.partition,
        scans: v.scans,
        labeled_scans: v.labeled_scans,
        points: v.points,
        failed: v.failed,
        lost: v.lost,
        counts,
        sweep,
        heat: Vec::new(),
        height,
        width,
        shard: v.shard,
    })
}

/// The number of areas of a partition read from a file (M, and I for the grid), refused unless
/// each is within the command line's limits (1 to [`MAX_AREAS`], I 1 to 360).
fn areas_within_limits(
    path: &Path,
    kind: PartitionKind,
    areas: usize,
    azimuth: Option<usize>,
) -> Result<usize> {
    let refuse =
        |what: String| Error::invalid(path, format!("{what}: not the record of a stats run"));
    if !(1..=MAX_AREAS).contains(&areas) {
        return Err(refuse(format!("{} areas (1 to {MAX_AREAS})", areas)));
    }
    match (kind, azimuth) {
        (PartitionKind::Grid, Some(i)) if (1..=360).contains(&i) => Ok(areas * i),
        (PartitionKind::Grid, i) => {
            Err(refuse(format!("a grid of {i:?} azimuth areas (1 to 360)")))
        }
        _ => Ok(areas),
    }
}

/// A CSV field, quoted when it holds a comma, a quote or a line break.
fn csv(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// `classes.csv`: one row per class (ignore first): index, name, type, points, proportion, and
/// the distribution over a1…aM.
pub fn classes_csv(s: &Summary) -> String {
    let labeled = s.labeled_points();
    let mut out = String::from("index,name,type,points,proportion");
    for a in 0..s.counts.areas {
        out.push(',');
        out.push_str(&area_name(a));
    }
    out.push('\n');
    for c in 0..s.counts.classes {
        let j = class_json(s, c, labeled);
        out.push_str(&format!(
            "{},{},{},{},{}",
            c,
            csv(&j.name),
            j.kind,
            j.points,
            j.proportion
        ));
        for d in j.distribution {
            out.push_str(&format!(",{d}"));
        }
        out.push('\n');
    }
    out
}

/// `entropy.csv` (with the sweep): rank, kind, areas, azimuth_areas, H(Y), H(Y|A), I(Y; A).
pub fn entropy_csv(s: &Summary) -> String {
    let mut out =
        String::from("rank,kind,areas,azimuth_areas,h_y,h_y_given_a,mutual_information\n");
    // no labeled point: the entropies are undefined, left empty (NaN to pandas)
    let defined = s.labeled_points() > 0;
    let val = |v: f64| {
        if defined {
            v.to_string()
        } else {
            String::new()
        }
    };
    for (k, (e, h)) in super::sweep::ranked(&s.sweep).into_iter().enumerate() {
        out.push_str(&format!(
            "{},{},{},{},{},{},{}\n",
            k + 1,
            e.kind.name(),
            e.areas,
            e.azimuth_areas.map_or(String::new(), |i| i.to_string()),
            val(h.h_y),
            val(h.h_y_given_a),
            val(h.mutual_information)
        ));
    }
    out
}

/// A bar of eight levels for a share in [0, 1].
fn bar(v: f64) -> char {
    const BARS: [char; 9] = [' ', '▁', '▂', '▃', '▄', '▅', '▆', '▇', '█'];
    BARS[((v * 8.0).round() as usize).min(8)]
}

/// `stats.md`: the paper's table, classes sorted by proportion (largest first), then the
/// entropies and, with the sweep, its ranking.
pub fn stats_md(s: &Summary) -> String {
    let labeled = s.labeled_points();
    let p = &s.partition;
    let mut out = format!(
        "# lasermix stats: {}, partition {} with {} areas\n\n",
        s.dataset,
        p.kind.name(),
        s.counts.areas
    );
    out.push_str(&format!(
        "{} scans ({} labeled), {} points, {} labeled points. {}.\n\n",
        s.scans, s.labeled_scans, s.points, labeled, p.area_0
    ));
    if labeled == 0 {
        out.push_str(&format!(
            "Note: {UNLABELED_NOTE}.\n\n| area | points | share |\n|---|---:|---:|\n"
        ));
        for a in 0..s.counts.areas {
            let n = s.counts.area_total(a, false);
            out.push_str(&format!(
                "| {} | {n} | {:.3}% |\n",
                area_name(a),
                100.0 * share(n, s.points)
            ));
        }
        if !s.sweep.is_empty() {
            out.push_str(
                "\nSweep: undefined (no labeled point, so no entropies; entropy.csv leaves them empty).\n",
            );
        }
        return out;
    }
    out.push_str("| class | type | proportion |");
    for a in 0..s.counts.areas {
        out.push_str(&format!(" {} |", area_name(a)));
    }
    out.push_str("\n|---|---|---:|");
    out.push_str(&"---:|".repeat(s.counts.areas));
    out.push('\n');
    let mut order: Vec<usize> = (1..s.counts.classes).collect();
    order.sort_by(|&a, &b| {
        s.counts
            .class_total(b)
            .cmp(&s.counts.class_total(a))
            .then(a.cmp(&b))
    });
    for c in order {
        let m = &s.classes[c];
        let name = m.name.replace('|', "\\|");
        out.push_str(&format!(
            "| {name} | {} | {:.3}% |",
            m.kind,
            100.0 * share(s.counts.class_total(c), labeled)
        ));
        for d in distribution(s, c) {
            out.push_str(&format!(" {:.1} {} |", 100.0 * d, bar(d)));
        }
        out.push('\n');
    }
    let e = entropies(&s.counts);
    out.push_str(&format!(
        "\nDistribution cells: % of the class's points in the area.\n\nH(Y) = {:.6} bits, H(Y|A) = {:.6} bits, I(Y; A) = {:.6} bits.\n",
        e.h_y, e.h_y_given_a, e.mutual_information
    ));
    if !s.sweep.is_empty() {
        out.push_str("\n## Sweep, ranked by H(Y|A)\n\n| rank | kind | areas | azimuth areas | H(Y\\|A) | I(Y; A) |\n|---:|---|---:|---:|---:|---:|\n");
        for (k, (e, h)) in super::sweep::ranked(&s.sweep).into_iter().enumerate() {
            out.push_str(&format!(
                "| {} | {} | {} | {} | {:.6} | {:.6} |\n",
                k + 1,
                e.kind.name(),
                e.areas,
                e.azimuth_areas.map_or("".into(), |i| i.to_string()),
                h.h_y_given_a,
                h.mutual_information
            ));
        }
    }
    out
}
