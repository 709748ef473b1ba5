//! Legends under the pictures: swatches with their names (classes, the A/B sources), and the range
//! colour scale — viridis from the data's 1st to its 99th percentile of range, logarithmic, so that indoor
//! scans (a few metres) use the whole scale as outdoor ones (tens of metres) do — stated in text and
//! drawn as a bar with ticks labelled in metres.

use super::canvas::Canvas;

/// The legend's background and text colours.
pub const BACKGROUND: [u8; 3] = [40, 40, 40];
const TEXT: [u8; 3] = [235, 235, 235];
const PAD: usize = 4;
/// The text's height in pixels (the charts' text, [`Canvas::text`]), a line's and a swatch's.
const TEXT_PX: f32 = 11.0;
const LINE: usize = 15;
const SWATCH: usize = 10;
const GAP: usize = 12;
/// The range scale bar's intervals between labelled ticks.
const TICKS: usize = 5;

/// One entry: a swatch of a colour (none: text only) and its text.
#[derive(Clone, Debug, PartialEq)]
pub struct Entry {
    /// the swatch's RGB colour; None: no swatch
    pub colour: Option<[u8; 3]>,
    /// the words drawn after the swatch
    pub text: String,
}

impl Entry {
    /// An entry of a swatch of `colour` and its text.
    pub fn swatch(colour: [u8; 3], text: impl Into<String>) -> Entry {
        Entry {
            colour: Some(colour),
            text: text.into(),
        }
    }
    /// An entry of text only.
    pub fn text(text: impl Into<String>) -> Entry {
        Entry {
            colour: None,
            text: text.into(),
        }
    }
    fn width(&self) -> usize {
        self.colour.map_or(0, |_| SWATCH + 4)
            + Canvas::text_width(&self.text, TEXT_PX).ceil() as usize
    }
}

/// A legend: entries flowing left to right (wrapping at the picture's width), and optionally a
/// range scale bar under them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Legend {
    /// the entries, in the order they are drawn
    pub entries: Vec<Entry>,
    /// the range scale bar drawn under them; None: no bar
    pub scale: Option<RangeScale>,
}

/// The colour scale of range: `lo` (and nearer) bright yellow, `hi` (and farther) dark purple,
/// logarithmic between ([`RangeScale::position`]), through viridis (perceptually uniform, readable in greyscale and by colour-blind readers);
/// empty pixels [`super::EMPTY`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RangeScale {
    /// the near end of the scale, in metres
    pub lo: f32,
    /// the far end of the scale, in metres
    pub hi: f32,
}

/// viridis (matplotlib's) as a degree-6 polynomial per channel in t ∈ [0, 1] (the fit of
/// shadertoy.com/view/WlfXRN, within 1/255 of the table), evaluated in f64 so that every machine
/// draws the same bytes.
const VIRIDIS: [[f64; 7]; 3] = [
    [
        0.277_727_327_223_417_7,
        0.105_093_043_108_577_4,
        -0.330_861_828_725_556_3,
        -4.634_230_498_983_486,
        6.228_269_936_347_081,
        4.776_384_997_670_288,
        -5.435_455_855_934_631,
    ],
    [
        0.005_407_344_544_966_578,
        1.404_613_529_898_575,
        0.214_847_559_468_213,
        -5.799_100_973_351_585,
        14.179_933_366_805_09,
        -13.745_145_377_746_01,
        4.645_852_612_178_535,
    ],
    [
        0.334_099_805_335_306_1,
        1.384_590_162_594_685,
        0.095_095_163_028_236_59,
        -19.332_440_956_279_87,
        56.690_552_600_681_05,
        -65.353_032_633_372_34,
        26.312_435_249_583_2,
    ],
];

/// viridis at `t` (0 dark purple … 1 yellow), clamped.
pub fn viridis(t: f64) -> [u8; 3] {
    let t = t.clamp(0.0, 1.0);
    VIRIDIS.map(|c| {
        let v = c.iter().rev().fold(0.0, |acc, &k| acc * t + k);
        (v.clamp(0.0, 1.0) * 255.0).round() as u8
    })
}

impl RangeScale {
    /// The scale of `range` (empty pixels are < 0): its 1st and 99th percentiles (nearest rank)
    /// over the filled pixels; `fallback` when no pixel is filled. When both are equal the scale
    /// spans 1 mm, so that it is never empty.
    pub fn of(range: &[f32], fallback: f32) -> RangeScale {
        let mut v: Vec<f32> = range.iter().copied().filter(|r| *r >= 0.0).collect();
        if v.is_empty() {
            return RangeScale {
                lo: 0.0,
                hi: fallback,
            };
        }
        v.sort_by(f32::total_cmp);
        let rank = |p: f64| v[((p * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
        let (lo, hi) = (rank(0.01), rank(0.99));
        RangeScale {
            lo,
            hi: if hi > lo { hi } else { lo + 1e-3 },
        }
    }

    /// Where range `r` lies on the scale, 0 at `lo` … 1 at `hi`, logarithmically: a scan's
    /// ranges crowd near the sensor (most of a street scan is within a fifth of its 99th
    /// percentile), and equal ratios of range get equal steps of colour.
    pub fn position(&self, r: f32) -> f64 {
        let lo = (self.lo as f64).max(1e-3);
        let hi = (self.hi as f64).max(lo * (1.0 + 1e-6));
        ((r as f64).max(lo).ln() - lo.ln()) / (hi.ln() - lo.ln())
    }

    /// The range at `position` `t` of the scale (its inverse).
    pub fn at(&self, t: f64) -> f32 {
        let lo = (self.lo as f64).max(1e-3);
        let hi = (self.hi as f64).max(lo * (1.0 + 1e-6));
        (lo * (hi / lo).powf(t)) as f32
    }

    /// The colour of a range: viridis' yellow at `lo`, its dark purple at `hi`.
    pub fn colour(&self, r: f32) -> [u8; 3] {
        viridis(1.0 - self.position(r).clamp(0.0, 1.0))
    }

    /// Every pixel's colour, empty pixels [`super::EMPTY`].
    pub fn rgb(&self, range: &[f32]) -> Vec<u8> {
        range
            .iter()
            .flat_map(|&r| {
                if r < 0.0 {
                    super::EMPTY
                } else {
                    self.colour(r)
                }
            })
            .collect()
    }

    /// The legend of this scale: what its two ends mean, in metres, empty pixels, and a bar from
    /// one end to the other with ticks and their ranges every fifth of the way.
    pub fn legend(&self) -> Legend {
        Legend {
            entries: vec![
                Entry::text("range (log scale), 1st-99th percentile:"),
                Entry::swatch(self.colour(self.lo), format!("{:.2} m", self.lo)),
                Entry::swatch(self.colour(self.hi), format!("{:.2} m", self.hi)),
                Entry::swatch(super::EMPTY, "empty"),
            ],
            scale: Some(*self),
        }
    }
}

/// Lays the entries out in lines no wider than `width`: (x, line) of each.
fn layout(entries: &[Entry], width: usize) -> (Vec<(usize, usize)>, usize) {
    let mut pos = Vec::new();
    let (mut x, mut line) = (PAD, 0);
    for e in entries {
        if x > PAD && x + e.width() > width.saturating_sub(PAD) {
            x = PAD;
            line += 1;
        }
        pos.push((x, line));
        x += e.width() + GAP;
    }
    let lines = if entries.is_empty() { 0 } else { line + 1 };
    (pos, lines)
}

impl Legend {
    /// The height of the legend under a picture `width` pixels wide.
    pub fn height(&self, width: usize) -> usize {
        let (_, lines) = layout(&self.entries, width);
        // the bar, then its ticks' labels
        let bar = if self.scale.is_some() { 2 * LINE } else { 0 };
        if lines == 0 && bar == 0 {
            return 0;
        }
        2 * PAD + lines * LINE + bar
    }

    /// Draws the legend into `canvas` from row `top` down; its words are also recorded as the
    /// PNG's `legend` text.
    pub fn draw(&self, canvas: &mut Canvas, top: usize) {
        let h = self.height(canvas.width);
        let fill = |c: &mut Canvas, x: usize, y: usize, w: usize, h: usize, colour| {
            c.fill_rect(x as i64, y as i64, w as i64, h as i64, colour)
        };
        fill(canvas, 0, top, canvas.width, h, BACKGROUND);
        let (pos, lines) = layout(&self.entries, canvas.width);
        for (e, &(x, line)) in self.entries.iter().zip(&pos) {
            let y = top + PAD + line * LINE;
            let mut tx = x;
            if let Some(c) = e.colour {
                // a light frame, so that a black or dark swatch shows on the background
                fill(canvas, x, y, SWATCH, SWATCH, [160; 3]);
                fill(canvas, x + 1, y + 1, SWATCH - 2, SWATCH - 2, c);
                tx += SWATCH + 4;
            }
            canvas.text(tx as f64, y as f64 - 1.0, TEXT_PX, TEXT, &e.text);
        }
        if !self.entries.is_empty() {
            let words: Vec<&str> = self.entries.iter().map(|e| e.text.as_str()).collect();
            canvas.note("legend", words.join("; "));
        }
        if let Some(s) = &self.scale {
            let y = top + PAD + lines * LINE;
            let len = canvas.width.saturating_sub(2 * PAD).max(1);
            let at = |i: usize| s.at(i as f64 / (len - 1).max(1) as f64);
            for i in 0..len {
                fill(canvas, PAD + i, y, 1, SWATCH, s.colour(at(i)));
            }
            // ticks every fifth of the bar, each with its range
            for k in 0..=TICKS {
                let i = (len - 1) * k / TICKS;
                fill(canvas, PAD + i, y + SWATCH, 1, 3, TEXT);
                let label = format!("{:.1} m", at(i));
                let w = Canvas::text_width(&label, TEXT_PX).ceil() as usize;
                let x = (PAD + i)
                    .saturating_sub(w / 2)
                    .clamp(PAD, canvas.width.saturating_sub(PAD + w).max(PAD));
                canvas.text(x as f64, (y + SWATCH + 2) as f64, TEXT_PX, TEXT, &label);
            }
        }
    }
}
