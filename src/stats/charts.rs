//! The pictures of `lasermix stats`, drawn on a [`Canvas`] with real text: `distribution.png`
//! (per class a row of bars over the areas, in the dataset's colours), `heatmaps.png` (every
//! class's range-view heatmap in one grid, titled, with a colour scale) with `heatmaps/<class>.png`
//! one by one, and, with the sweep, `entropy.png` (H(Y|A) against M, a line per partition kind).
//! Every PNG carries its title, class names and colours as text chunks too.

use crate::core::error::Result;
use crate::geometry::partition::PartitionKind;
use crate::render::canvas::{Canvas, BLACK, GREY, WHITE};
use crate::stats::report::{area_name, distribution};
use crate::stats::Summary;
use std::path::{Path, PathBuf};

/// Draws every picture of `s` into `out`; returns the files written (relative to `out`).
pub fn write_all(out: &Path, s: &Summary) -> Result<Vec<PathBuf>> {
    let mut files = vec![PathBuf::from("distribution.png")];
    distribution_png(s).save(&out.join("distribution.png"))?;
    heatmaps_png(s).save(&out.join("heatmaps.png"))?;
    files.push("heatmaps.png".into());
    // the single heatmaps differ only in their title and panel: the rest is drawn once
    let template = heatmap_template(s);
    let mut cv = template.clone();
    for (c, name) in heatmap_names(s) {
        let rel = PathBuf::from("heatmaps").join(name);
        cv.rgb.copy_from_slice(&template.rgb);
        cv.texts.clear();
        draw_heatmap(&mut cv, s, c);
        cv.save(&out.join(&rel))?;
        files.push(rel);
    }
    // without labeled points the entropies are undefined: no lines to draw
    if !s.sweep.is_empty() && s.labeled_points() > 0 {
        entropy_png(s).save(&out.join("entropy.png"))?;
        files.push("entropy.png".into());
    }
    Ok(files)
}

fn hex(c: [u8; 3]) -> String {
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

/// The classes drawn: 1…C with points, largest first; without labels, the ignore row (all points).
fn drawn_classes(s: &Summary) -> Vec<usize> {
    if s.labeled_points() == 0 {
        return vec![0];
    }
    let mut v: Vec<usize> = (1..s.counts.classes).collect();
    v.sort_by(|&a, &b| {
        s.counts
            .class_total(b)
            .cmp(&s.counts.class_total(a))
            .then(a.cmp(&b))
    });
    v
}

fn label(s: &Summary, c: usize) -> String {
    if s.labeled_points() == 0 {
        "all points (no labels)".into()
    } else {
        s.classes[c].name.clone()
    }
}

fn notes(cv: &mut Canvas, s: &Summary, title: &str, classes: &[usize]) {
    cv.note("Title", title);
    cv.note("Software", "lasermix stats");
    let names: Vec<String> = classes.iter().map(|&c| label(s, c)).collect();
    cv.note("Classes", names.join("\n"));
    let colors: Vec<String> = classes
        .iter()
        .map(|&c| format!("{} {}", label(s, c), hex(s.classes[c].color)))
        .collect();
    cv.note("Colors", colors.join("\n"));
}

/// `distribution.png`.
pub fn distribution_png(s: &Summary) -> Canvas {
    let classes = drawn_classes(s);
    let m = s.counts.areas;
    let size = 13.0;
    let names: Vec<String> = classes.iter().map(|&c| label(s, c)).collect();
    let lw = names
        .iter()
        .map(|n| Canvas::text_width(n, size))
        .fold(100.0, f64::max)
        .ceil() as i64
        + 34;
    let cw = (720 / m as i64).clamp(10, 64);
    let rh = 28i64;
    let (top, head) = (46i64, 22i64);
    let pw = 90i64;
    let footer = format!(
        "area ({}); bar = share of the class's points",
        s.partition.area_0
    );
    let width =
        (lw + cw * m as i64 + pw + 20).max(lw + Canvas::text_width(&footer, 12.0) as i64 + 20);
    let height = top + head + rh * classes.len() as i64 + 56;
    let mut cv = Canvas::new(width as usize, height as usize, WHITE);
    let title = format!(
        "Class distribution over {} areas ({}), {}",
        m,
        s.partition.kind.name(),
        s.dataset
    );
    cv.text(10.0, 10.0, 16.0, BLACK, &title);
    cv.text(10.0, (top + 2) as f64, 12.0, GREY, "class");
    cv.text_right((width - 16) as f64, (top + 2) as f64, 12.0, GREY, "share");
    let labeled = s.labeled_points().max(1);
    for a in 0..m {
        let x = lw + cw * a as i64;
        if cw >= 22 || a % 4 == 0 {
            cv.text_centered(
                (x + cw / 2) as f64,
                (top + 2) as f64,
                12.0,
                BLACK,
                &area_name(a),
            );
        }
    }
    for (row, &c) in classes.iter().enumerate() {
        let y = top + head + rh * row as i64;
        let color = s.classes[c].color;
        cv.fill_rect(8, y + 5, 14, 14, color);
        cv.rect_outline(8, y + 5, 14, 14, GREY);
        cv.text(28.0, (y + 4) as f64, size, BLACK, &names[row]);
        let dist = if s.labeled_points() == 0 {
            (0..m)
                .map(|a| s.counts.get(0, a) as f64 / s.points.max(1) as f64)
                .collect()
        } else {
            distribution(s, c)
        };
        for (a, d) in dist.iter().enumerate() {
            let x = lw + cw * a as i64;
            cv.fill_rect(x + 1, y + 1, cw - 2, rh - 2, [238, 238, 238]);
            // the bar below a band for the value, so that no bar covers its number
            let text_band = if cw >= 44 { 13 } else { 0 };
            let bh = (d * (rh - 4 - text_band) as f64).round() as i64;
            cv.fill_rect(x + 2, y + rh - 2 - bh, cw - 4, bh, color);
            if cw >= 44 && *d > 0.0 {
                cv.text_centered(
                    (x + cw / 2) as f64,
                    (y + 1) as f64,
                    10.0,
                    [60, 60, 60],
                    &format!("{:.0}%", 100.0 * d),
                );
            }
        }
        let share = if s.labeled_points() == 0 {
            1.0
        } else {
            s.counts.class_total(c) as f64 / labeled as f64
        };
        cv.text_right(
            (width - 16) as f64,
            (y + 5) as f64,
            12.0,
            BLACK,
            &format!("{:.3}%", 100.0 * share),
        );
    }
    let y = top + head + rh * classes.len() as i64 + 8;
    cv.text(lw as f64, y as f64, 12.0, BLACK, &footer);
    notes(&mut cv, s, &title, &classes);
    cv
}

/// A five-stop approximation of viridis, for t in [0, 1].
fn palette(t: f64) -> [u8; 3] {
    const STOPS: [[f64; 3]; 5] = [
        [68.0, 1.0, 84.0],
        [59.0, 82.0, 139.0],
        [33.0, 145.0, 140.0],
        [94.0, 201.0, 98.0],
        [253.0, 231.0, 37.0],
    ];
    let t = t.clamp(0.0, 1.0) * 4.0;
    let i = (t.floor() as usize).min(3);
    let f = t - i as f64;
    std::array::from_fn(|k| (STOPS[i][k] + (STOPS[i + 1][k] - STOPS[i][k]) * f).round() as u8)
}

const EMPTY: [u8; 3] = [24, 24, 24];

/// A heatmap's values: the plane itself where no binning is needed, else the bins' sums.
enum Bins<'a> {
    Plane(&'a [u32]),
    Sums(Vec<u64>),
}

/// Colours the pixels of `line` by their values: from `lut` where it holds them, else `color`.
#[inline]
fn paint(
    line: &mut [u8],
    values: impl Iterator<Item = u64>,
    lut: &[[u8; 3]],
    color: &impl Fn(u64) -> [u8; 3],
) {
    for (px, n) in line.chunks_exact_mut(3).zip(values) {
        px.copy_from_slice(&lut.get(n as usize).copied().unwrap_or_else(|| color(n)));
    }
}

/// Class `c`'s heatmap binned to at most `max_w` columns (sums), as (width, values, max).
fn binned(s: &Summary, c: usize, max_w: usize) -> (usize, Bins<'_>, u64) {
    let (h, w) = (s.height, s.width);
    let f = w.div_ceil(max_w).max(1);
    let bw = w.div_ceil(f);
    let plane = &s.heat[c * h * w..(c + 1) * h * w];
    if f == 1 {
        let max = plane.iter().copied().max().unwrap_or(0);
        return (bw, Bins::Plane(plane), u64::from(max));
    }
    let sum = |b: &[u32]| b.iter().map(|&x| u64::from(x)).sum::<u64>();
    let v: Vec<u64> = if w % f == 0 {
        // the bins never straddle two rows
        plane.chunks_exact(f).map(sum).collect()
    } else {
        let mut v = Vec::with_capacity(h * bw);
        for row in plane.chunks_exact(w.max(1)) {
            v.extend(row.chunks(f).map(sum));
        }
        v
    };
    let max = v.iter().copied().max().unwrap_or(0);
    (bw, Bins::Sums(v), max)
}

/// Draws a heatmap panel at (x, y), each row `rep` pixels high; a log colour scale to `max`
/// (colours of the counts up to 4096 looked up, larger ones computed).
fn panel(cv: &mut Canvas, at: (i64, i64), (bw, v, max): (usize, &Bins, u64), h: usize, rep: usize) {
    let (x, y) = at;
    let lmax = (1.0 + max as f64).ln().max(1e-9);
    let color = |n: u64| {
        if n == 0 {
            EMPTY
        } else {
            palette((1.0 + n as f64).ln() / lmax)
        }
    };
    let lut: Vec<[u8; 3]> = (0..=max.min(4096)).map(color).collect();
    let (x, y) = (x.max(0) as usize, y.max(0) as usize);
    let cols = bw.min(cv.width.saturating_sub(x));
    for r in 0..h {
        // the row's first line coloured in place, the repeats copied from it
        let y0 = y + r * rep;
        if y0 >= cv.height {
            break;
        }
        let at = 3 * (y0 * cv.width + x);
        let line = &mut cv.rgb[at..at + 3 * cols];
        let row = r * bw..(r + 1) * bw;
        match v {
            Bins::Plane(p) => paint(line, p[row].iter().map(|&n| u64::from(n)), &lut, &color),
            Bins::Sums(s) => paint(line, s[row].iter().copied(), &lut, &color),
        }
        for k in 1..rep {
            let yy = y0 + k;
            if yy < cv.height {
                cv.rgb
                    .copy_within(at..at + 3 * cols, 3 * (yy * cv.width + x));
            }
        }
    }
}

/// The colour scale: a gradient bar from 1 to the panel's maximum, logarithmic.
fn scale_bar(cv: &mut Canvas, x: i64, y: i64, w: i64, what: &str) {
    cv.fill_rect(x, y, 18, 14, EMPTY);
    cv.text((x + 22) as f64, y as f64, 11.0, BLACK, "0");
    let x0 = x + 40;
    for i in 0..w {
        cv.fill_rect(x0 + i, y, 1, 14, palette(i as f64 / (w - 1).max(1) as f64));
    }
    cv.rect_outline(x0, y, w, 14, GREY);
    cv.text(x0 as f64, (y + 16) as f64, 11.0, BLACK, "1");
    cv.text_right((x0 + w) as f64, (y + 16) as f64, 11.0, BLACK, "max");
    cv.text((x0 + w + 10) as f64, y as f64, 11.0, BLACK, what);
}

fn rows_repeat(h: usize) -> usize {
    (128 / h.max(1)).clamp(1, 8)
}

/// `heatmaps.png`: every drawn class in a grid of two columns.
pub fn heatmaps_png(s: &Summary) -> Canvas {
    let classes = drawn_classes(s);
    let rep = rows_repeat(s.height);
    let (pw, ph) = (s.width.min(512), s.height * rep);
    let bw = s.width.div_ceil(s.width.div_ceil(512).max(1));
    let (gap, th) = (14i64, 20i64);
    let cols = 2usize;
    let nrows = classes.len().div_ceil(cols);
    let width = cols as i64 * (pw as i64 + gap) + gap;
    let height = 44 + nrows as i64 * (th + ph as i64 + gap) + 60;
    let mut cv = Canvas::new(width as usize, height as usize, WHITE);
    let title = format!(
        "Range-view heatmaps per class ({}x{}), {}",
        s.height, s.width, s.dataset
    );
    cv.text(gap as f64, 12.0, 16.0, BLACK, &title);
    for (k, &c) in classes.iter().enumerate() {
        let x = gap + (k % cols) as i64 * (pw as i64 + gap);
        let y = 44 + (k / cols) as i64 * (th + ph as i64 + gap);
        let (_, v, max) = binned(s, c, 512);
        cv.fill_rect(x, y + 3, 12, 12, s.classes[c].color);
        cv.rect_outline(x, y + 3, 12, 12, GREY);
        cv.text(
            (x + 16) as f64,
            (y + 1) as f64,
            13.0,
            BLACK,
            &format!("{}  (max {max} points per pixel)", label(s, c)),
        );
        panel(&mut cv, (x, y + th), (bw, &v, max), s.height, rep);
    }
    let y = height - 48;
    scale_bar(
        &mut cv,
        gap,
        y,
        300,
        &format!(
            "points per pixel, log scale, to each panel's max ({} columns per pixel column)",
            s.width.div_ceil(512).max(1)
        ),
    );
    notes(&mut cv, s, &title, &classes);
    cv
}

/// The longest class name kept in a heatmap's file name, in bytes (a file name may have 255).
const MAX_NAME: usize = 100;

/// A heatmap's file name stem for class `c` named `name`: anything but letters, digits, `-` and
/// `_` as `_`; an empty name is `class-C`, and one longer than [`MAX_NAME`] is cut there with
/// `-C` appended (a label configuration is untrusted input: its names never make a hidden file or
/// a name the file system refuses).
fn heatmap_stem(name: &str, c: usize) -> String {
    let mut base: String = name
        .chars()
        .map(|ch| {
            if ch.is_ascii_alphanumeric() || ch == '-' || ch == '_' {
                ch
            } else {
                '_'
            }
        })
        .collect();
    if base.is_empty() {
        base = format!("class-{c}");
    } else if base.len() > MAX_NAME {
        base.truncate(MAX_NAME);
        base.push_str(&format!("-{c}"));
    }
    base
}

/// The file names of the single heatmaps (`heatmap_stem`); a repeated name gets its class
/// index appended.
pub fn heatmap_names(s: &Summary) -> Vec<(usize, String)> {
    let mut seen = std::collections::HashSet::new();
    drawn_classes(s)
        .into_iter()
        .map(|c| {
            let base = heatmap_stem(&label(s, c), c);
            let mut name = format!("{base}.png");
            if !seen.insert(name.clone()) {
                name = format!("{base}-{c}.png");
                seen.insert(name.clone());
            }
            (c, name)
        })
        .collect()
}

/// `heatmaps/<class>.png`: one class at full width.
pub fn heatmap_png(s: &Summary, c: usize) -> Canvas {
    let mut cv = heatmap_template(s);
    draw_heatmap(&mut cv, s, c);
    cv
}

/// What every `heatmaps/<class>.png` of `s` shares: the canvas and the colour scale under the
/// panel (nothing drawn later overlaps it).
fn heatmap_template(s: &Summary) -> Canvas {
    let rep = rows_repeat(s.height);
    let bw = s.width.div_ceil(s.width.div_ceil(4096).max(1));
    let width = (bw as i64 + 20).max(560);
    let height = 34 + (s.height * rep) as i64 + 56;
    let mut cv = Canvas::new(width as usize, height as usize, WHITE);
    // twenty of these per run: the faster encoding
    cv.adaptive = false;
    scale_bar(&mut cv, 10, height - 40, 300, "points per pixel, log scale");
    cv
}

/// Class `c`'s swatch, title and panel on a [`heatmap_template`].
fn draw_heatmap(cv: &mut Canvas, s: &Summary, c: usize) {
    let rep = rows_repeat(s.height);
    let (bw, v, max) = binned(s, c, 4096);
    let title = format!(
        "{}: {} points, max {max} per pixel",
        label(s, c),
        s.counts.class_total(c)
    );
    cv.fill_rect(10, 11, 14, 14, s.classes[c].color);
    cv.rect_outline(10, 11, 14, 14, GREY);
    cv.text(30.0, 8.0, 15.0, BLACK, &title);
    panel(cv, (10, 34), (bw, &v, max), s.height, rep);
    notes(cv, s, &title, &[c]);
}

/// The line colours of the partition kinds in `entropy.png`.
fn kind_color(k: PartitionKind) -> [u8; 3] {
    match k {
        PartitionKind::Inclination => [31, 119, 180],
        PartitionKind::Beam => [255, 127, 14],
        PartitionKind::Azimuth => [44, 160, 44],
        PartitionKind::Grid => [214, 39, 40],
        PartitionKind::Radius => [148, 103, 189],
        PartitionKind::Random => [127, 127, 127],
    }
}

/// The grid's line in `entropy.png`: I = 2 (mix's default `--azimuth-areas`), M = 1…6.
const GRID_I: usize = 2;

/// A line of `entropy.png`: its legend, colour and (M, H(Y|A)) points.
type Line = (String, [u8; 3], Vec<(usize, f64)>);

/// `entropy.png`: H(Y|A) against M, one line per kind, and H(Y) dashed.
pub fn entropy_png(s: &Summary) -> Canvas {
    let (width, height) = (780i64, 460i64);
    let (x0, y0, pw, ph) = (70i64, 50i64, 500i64, 330i64);
    let mut cv = Canvas::new(width as usize, height as usize, WHITE);
    let title = format!("H(Y|A) against the number of areas M, {}", s.dataset);
    cv.text(x0 as f64, 14.0, 16.0, BLACK, &title);
    let hy = crate::stats::entropy::entropies(&s.counts).h_y;
    let mut lines: Vec<Line> = Vec::new();
    for kind in PartitionKind::ALL {
        let pts: Vec<(usize, f64)> = s
            .sweep
            .iter()
            .filter(|e| e.kind == kind && e.azimuth_areas.is_none_or(|i| i == GRID_I))
            .map(|e| {
                (
                    e.areas,
                    crate::stats::entropy::entropies(&e.counts).h_y_given_a,
                )
            })
            .collect();
        if !pts.is_empty() {
            let name = if kind == PartitionKind::Grid {
                format!("grid (I = {GRID_I})")
            } else {
                kind.name().to_string()
            };
            lines.push((name, kind_color(kind), pts));
        }
    }
    let ymax = lines
        .iter()
        .flat_map(|l| l.2.iter().map(|p| p.1))
        .fold(hy, f64::max);
    let ymax = ((ymax * 2.0).ceil() / 2.0).max(0.5);
    let px = |m: f64| x0 as f64 + (m - 1.0) / 7.0 * pw as f64;
    let py = |v: f64| (y0 + ph) as f64 - v / ymax * ph as f64;
    cv.rect_outline(x0, y0, pw + 1, ph + 1, GREY);
    for m in 1..=8 {
        let x = px(m as f64);
        cv.line(
            (x, (y0 + ph) as f64),
            (x, (y0 + ph + 5) as f64),
            1,
            BLACK,
            0,
        );
        cv.text_centered(x, (y0 + ph + 8) as f64, 12.0, BLACK, &m.to_string());
    }
    let ticks = 5;
    for t in 0..=ticks {
        let v = ymax * t as f64 / ticks as f64;
        let y = py(v);
        cv.line(((x0 - 5) as f64, y), (x0 as f64, y), 1, BLACK, 0);
        if t > 0 && t < ticks {
            cv.line(
                (x0 as f64 + 1.0, y),
                ((x0 + pw) as f64, y),
                1,
                [232, 232, 232],
                0,
            );
        }
        cv.text_right((x0 - 8) as f64, y - 7.0, 12.0, BLACK, &format!("{v:.2}"));
    }
    cv.text_centered(
        (x0 + pw / 2) as f64,
        (y0 + ph + 26) as f64,
        13.0,
        BLACK,
        "M (number of areas)",
    );
    cv.text(8.0, (y0 - 22) as f64, 13.0, BLACK, "H(Y|A), bits");
    cv.line((px(1.0), py(hy)), (px(8.0), py(hy)), 1, BLACK, 6);
    cv.text(px(8.0) - 40.0, py(hy) - 17.0, 12.0, BLACK, "H(Y)");
    // a line that lies on one drawn before it, within 3 pixels at every M (beam and inclination
    // groups are nearly the same rows of a sensor with evenly spaced beams), is drawn dashed over
    // it with smaller markers, so that both colours show; its legend says which it equals (=) or
    // nearly equals (≈)
    let near = |a: &[(usize, f64)], b: &[(usize, f64)], tol: f64| {
        a.len() == b.len()
            && a.iter()
                .zip(b)
                .all(|(p, q)| p.0 == q.0 && (py(p.1) - py(q.1)).abs() <= tol)
    };
    let equals: Vec<Option<(usize, bool)>> = (0..lines.len())
        .map(|k| {
            (0..k)
                .find(|&j| near(&lines[j].2, &lines[k].2, 3.0))
                .map(|j| (j, near(&lines[j].2, &lines[k].2, 1e-6)))
        })
        .collect();
    for (k, (_, color, pts)) in lines.iter().enumerate() {
        let (dash, mark) = if equals[k].is_some() { (6, 2) } else { (0, 3) };
        for w in pts.windows(2) {
            cv.line(
                (px(w[0].0 as f64), py(w[0].1)),
                (px(w[1].0 as f64), py(w[1].1)),
                2,
                *color,
                dash,
            );
        }
        for p in pts {
            let (x, y) = (px(p.0 as f64) as i64, py(p.1) as i64);
            cv.fill_rect(x - mark, y - mark, 2 * mark + 1, 2 * mark + 1, *color);
        }
    }
    let legend: Vec<String> = (0..lines.len())
        .map(|k| match equals[k] {
            Some((j, exact)) => {
                format!(
                    "{} ({} {})",
                    lines[k].0,
                    if exact { "=" } else { "≈" },
                    lines[j].0
                )
            }
            None => lines[k].0.clone(),
        })
        .collect();
    let lx = x0 + pw + 24;
    for (k, (name, (_, color, _))) in legend.iter().zip(&lines).enumerate() {
        let y = y0 + 10 + 24 * k as i64;
        cv.line(
            (lx as f64, (y + 8) as f64),
            ((lx + 26) as f64, (y + 8) as f64),
            3,
            *color,
            if equals[k].is_some() { 6 } else { 0 },
        );
        cv.text((lx + 34) as f64, y as f64, 13.0, BLACK, name);
    }
    cv.note("Title", &title);
    cv.note("Software", "lasermix stats");
    cv.note("Legend", legend.join("\n"));
    cv
}

#[cfg(test)]
mod name_tests {
    use super::heatmap_stem;

    /// Before: a class named "" was written `heatmaps/.png`, and a 5000-character name failed with
    /// ENAMETOOLONG after the pictures before it were written.
    #[test]
    fn class_names_make_plain_file_names_of_a_bounded_length() {
        assert_eq!(heatmap_stem("car", 1), "car");
        assert_eq!(heatmap_stem("other-ground", 12), "other-ground");
        assert_eq!(heatmap_stem("a b/c", 3), "a_b_c");
        assert_eq!(heatmap_stem("", 7), "class-7");
        let long = heatmap_stem(&"x".repeat(5000), 4);
        assert_eq!(long.len(), 102, "{long}");
        assert!(long.ends_with("-4"));
    }
}
