//! Legends under the pictures: swatches with their names (classes, the A/B sources), and the range
//! colour scale — a greyscale from the data's 1st to its 99th percentile of range, so that indoor
//! scans (a few metres) use the whole scale as outdoor ones (tens of metres) do — stated in text and
//! drawn as a bar.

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

/// One entry: a swatch of a colour (none: text only) and its text.
#[derive(Clone, Debug, PartialEq)]
pub struct Entry {
    pub colour: Option<[u8; 3]>,
    pub text: String,
}

impl Entry {
    pub fn swatch(colour: [u8; 3], text: impl Into<String>) -> Entry {
        Entry {
            colour: Some(colour),
            text: text.into(),
        }
    }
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
    pub entries: Vec<Entry>,
    pub scale: Option<RangeScale>,
}

/// The greyscale of range: `lo` (and nearer) white, `hi` (and farther) dark grey, linear between;
/// empty pixels black.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RangeScale {
    pub lo: f32,
    pub hi: f32,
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

    /// The grey of a range: 255 at `lo`, 55 at `hi`.
    pub fn grey(&self, r: f32) -> u8 {
        let t = ((r - self.lo) / (self.hi - self.lo)).clamp(0.0, 1.0);
        (255.0 - 200.0 * t).round() as u8
    }

    /// Every pixel's colour: its grey, empty pixels black.
    pub fn rgb(&self, range: &[f32]) -> Vec<u8> {
        range
            .iter()
            .flat_map(|&r| {
                let v = if r < 0.0 { 0 } else { self.grey(r) };
                [v, v, v]
            })
            .collect()
    }

    /// The legend of this scale: what white and dark mean, in metres, and a bar from one to the other.
    pub fn legend(&self) -> Legend {
        Legend {
            entries: vec![
                Entry::text("range, 1st-99th percentile:"),
                Entry::swatch([255; 3], format!("{:.2} m", self.lo)),
                Entry::swatch([55; 3], format!("{:.2} m", self.hi)),
                Entry::swatch([0; 3], "empty"),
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
        let bar = if self.scale.is_some() { LINE } else { 0 };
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
            for i in 0..len {
                let r = s.lo + (s.hi - s.lo) * i as f32 / (len - 1).max(1) as f32;
                fill(canvas, PAD + i, y, 1, SWATCH, [s.grey(r); 3]);
            }
        }
    }
}
