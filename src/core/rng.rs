//! A small seeded random generator (SplitMix64 seeding xoshiro256**), so that every seeded result
//! is the same on every platform and with every thread count, independent of any crate's versioning.

/// The seeded streams of [`Rng::derive`], one per use, so that two uses never draw the same
/// numbers by sharing a stream id ([`Stream::id`]). The fixed streams keep the ids they had as
/// integer literals (1, 3, 5, 7, 98, 99), so split and mix outputs are unchanged; every fixed id is
/// below [`SYNTH_SCANS_BASE`]. The per-sequence scan streams of synth take `SYNTH_SCANS_BASE +
/// sequence`, out of reach of every fixed id. (Until 0.1.0 they took `2 + sequence`, which met
/// the fixed ids 3, 5, 7, 98 and 99 at sequences 1, 3, 5, 96 and 97; moving them changed the bytes
/// of every synthetic scan, and `fixtures/` was remade.) The tests below enforce both rules.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stream {
    /// synth: the street scene of each sequence (item: the sequence); id 1
    SynthScene,
    /// synth: the scans of one sequence (item: the frame); id `SYNTH_SCANS_BASE + sequence`
    SynthScans {
        /// the sequence whose scans the stream draws
        sequence: u32,
    },
    /// mix: the labeled scan drawn for each unlabeled one (item: the pair); id 3
    MixPick,
    /// mix: the randomness of mixing each pair (item: the pair); id 5
    MixPair,
    /// split: the growth order of each sequence in a sequential split (item: the sequence); id 7
    SplitGrowth,
    /// synth: the nuScenes category tokens (item: the category index); id 98
    SynthCategoryTokens,
    /// synth: the other nuScenes table tokens (item: 0); id 99
    SynthTableTokens,
    /// stats: the area of every point under `--partition random` (item: the scan's index in
    /// its dataset); id 11
    StatsRandom,
}

/// The first id of synth's per-sequence scan streams; every fixed stream's id is below it.
pub const SYNTH_SCANS_BASE: u64 = 1 << 40;

impl Stream {
    /// The number mixed into the seed.
    pub const fn id(self) -> u64 {
        match self {
            Stream::SynthScene => 1,
            Stream::SynthScans { sequence } => SYNTH_SCANS_BASE + sequence as u64,
            Stream::MixPick => 3,
            Stream::MixPair => 5,
            Stream::SplitGrowth => 7,
            Stream::SynthCategoryTokens => 98,
            Stream::SynthTableTokens => 99,
            Stream::StatsRandom => 11,
        }
    }
}

/// The seeded generator: xoshiro256** with its state seeded by SplitMix64.
#[derive(Clone, Debug)]
pub struct Rng {
    s: [u64; 4],
}

fn splitmix(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Rng {
    /// A generator seeded with `seed` (SplitMix64 from `seed` fills the four state words).
    pub fn new(seed: u64) -> Self {
        let mut st = seed;
        Rng {
            s: [
                splitmix(&mut st),
                splitmix(&mut st),
                splitmix(&mut st),
                splitmix(&mut st),
            ],
        }
    }
    /// A generator for one item of a seeded stream (a scan, a pair), independent of the others.
    pub fn derive(seed: u64, stream: Stream, item: u64) -> Self {
        let mut st = seed
            ^ stream.id().wrapping_mul(0xA24B_AED4_963E_E407)
            ^ item.wrapping_mul(0x9FB2_1C65_1E98_DF25);
        splitmix(&mut st);
        Rng::new(splitmix(&mut st))
    }
    /// The next 64 uniformly random bits (one xoshiro256** step).
    pub fn next_u64(&mut self) -> u64 {
        let r = self.s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = self.s[1] << 17;
        self.s[2] ^= self.s[0];
        self.s[3] ^= self.s[1];
        self.s[1] ^= self.s[2];
        self.s[0] ^= self.s[3];
        self.s[2] ^= t;
        self.s[3] = self.s[3].rotate_left(45);
        r
    }
    /// Uniform in [0, 1).
    pub fn f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    /// Uniform in [lo, hi): `lo + (hi − lo)·f64()`, one draw.
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.f64()
    }
    /// Uniform integer in [0, n), unbiased (Lemire's method); 0 when n is 0 (drawing nothing).
    pub fn below(&mut self, n: u64) -> u64 {
        if n == 0 {
            return 0;
        }
        loop {
            let m = (self.next_u64() as u128) * (n as u128);
            let lo = m as u64;
            if lo >= n.wrapping_neg() % n {
                return (m >> 64) as u64;
            }
        }
    }
    /// True with probability `p`: one [`Rng::f64`] draw below `p`.
    pub fn chance(&mut self, p: f64) -> bool {
        self.f64() < p
    }
    /// Standard normal (Box-Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.f64().max(1e-300);
        let u2 = self.f64();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
    /// Fisher-Yates shuffle.
    pub fn shuffle<T>(&mut self, v: &mut [T]) {
        for i in (1..v.len()).rev() {
            let j = self.below(i as u64 + 1) as usize;
            v.swap(i, j);
        }
    }
    /// 32 lowercase hex digits, like a nuScenes token.
    pub fn token(&mut self) -> String {
        format!("{:016x}{:016x}", self.next_u64(), self.next_u64())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn below_stays_in_range_and_same_seed_repeats() {
        let mut a = Rng::new(7);
        let mut b = Rng::new(7);
        for _ in 0..1000 {
            let x = a.below(10);
            assert!(x < 10);
            assert_eq!(x, b.below(10));
        }
        assert_ne!(Rng::new(1).next_u64(), Rng::new(2).next_u64());
    }

    /// Every fixed stream; the match in `fixed_index` makes a new variant fail to compile until
    /// it is listed here too.
    const FIXED: [Stream; 7] = [
        Stream::SynthScene,
        Stream::MixPick,
        Stream::MixPair,
        Stream::SplitGrowth,
        Stream::SynthCategoryTokens,
        Stream::SynthTableTokens,
        Stream::StatsRandom,
    ];
    const LEGACY_IDS: [u64; 7] = [1, 3, 5, 7, 98, 99, 11];

    fn fixed_index(s: Stream) -> Option<usize> {
        match s {
            Stream::SynthScans { .. } => None,
            Stream::SynthScene => Some(0),
            Stream::MixPick => Some(1),
            Stream::MixPair => Some(2),
            Stream::SplitGrowth => Some(3),
            Stream::SynthCategoryTokens => Some(4),
            Stream::SynthTableTokens => Some(5),
            Stream::StatsRandom => Some(6),
        }
    }

    #[test]
    fn streams_keep_their_ids_and_none_can_collide() {
        for (i, s) in FIXED.iter().enumerate() {
            assert_eq!(fixed_index(*s), Some(i));
            let id = s.id();
            assert!(id < SYNTH_SCANS_BASE, "{s:?}");
            for t in &FIXED[i + 1..] {
                assert_ne!(id, t.id(), "{s:?} and {t:?}");
            }
        }
        // today's ids of the fixed streams: split and mix outputs depend on them
        let ids: Vec<u64> = FIXED.iter().map(|s| s.id()).collect();
        assert_eq!(ids, LEGACY_IDS);
        for sequence in [0, 1, 3, 5, 96, 97, u32::MAX] {
            let id = Stream::SynthScans { sequence }.id();
            assert!(id >= SYNTH_SCANS_BASE && !ids.contains(&id), "{sequence}");
        }
    }

    // Known answers, computed with an independent Python transcription of the algorithm.
    const KAT_NEW_0: [u64; 3] = [0x99ec5f36cb75f2b4, 0xbf6e1f784956452a, 0x1a5f849d4933e6e0];
    const KAT_NEW_7: [u64; 3] = [0xb358faf74ef9765a, 0x475c3d964f482cd2, 0xd6f1d349952c7996];
    const KAT_NEW_1205: [u64; 3] = [0x4b2e8d4e7f9d339a, 0xd299548e665848fc, 0x756ef35d804d6996];
    const KAT_NEW_MAX: [u64; 3] = [0x8f5520d52a7ead08, 0xc476a018caa1802d, 0x81de31c0d260469e];
    const KAT_DERIVE_7_SCENE_0: [u64; 3] =
        [0x2c72dbe746c6abbc, 0x5655a07f3696d249, 0x65390ce99292a2c0];
    const KAT_DERIVE_7_SCANS0_1: [u64; 3] =
        [0x01d276aeee34e4b1, 0xa368e9384630ad32, 0xa65a11fb3910275b];
    const KAT_DERIVE_1205_PICK_3: [u64; 3] =
        [0x96008de12723afbe, 0xf12759dbcdcd89b0, 0xbd2ca3ab14cb5416];
    const KAT_DERIVE_1205_PAIR_0: [u64; 3] =
        [0x27d987a46f6cabb2, 0x82322e51e63fe3cc, 0x0cc4afcd28abefcd];
    const KAT_DERIVE_0_GROWTH_2: [u64; 3] =
        [0xb2836c29a89672e9, 0xec86e3c288b862f6, 0xffebcd110cbaaab9];
    const KAT_DERIVE_7_CAT_17: [u64; 3] =
        [0x91516c61140c5d87, 0x2fe8316253dfa87c, 0x58a6cd74c1c5842b];
    const KAT_DERIVE_7_TABLES_0: [u64; 3] =
        [0xe4a7305c9a7f01e7, 0x4c1bb4bf3c5ada10, 0x075335797d305d85];
    const KAT_BELOW_42: u64 = 83;
    const KAT_F64_42: u64 = 0x3fd84136619b444e;
    const KAT_TOKEN_42: &str = "15780b2e0c2ec7166104d9866d113a7e";
    const KAT_SHUFFLE_42: [u32; 10] = [9, 1, 4, 2, 8, 7, 6, 5, 3, 0];

    /// Known answers: the generator is hand-written so that these never change. A failure here
    /// means every seeded output (synth, split, mix) has changed.
    #[test]
    fn known_answers() {
        let first = |mut r: Rng| [r.next_u64(), r.next_u64(), r.next_u64()];
        assert_eq!(first(Rng::new(0)), KAT_NEW_0);
        assert_eq!(first(Rng::new(7)), KAT_NEW_7);
        assert_eq!(first(Rng::new(1205)), KAT_NEW_1205);
        assert_eq!(first(Rng::new(u64::MAX)), KAT_NEW_MAX);
        assert_eq!(
            first(Rng::derive(7, Stream::SynthScene, 0)),
            KAT_DERIVE_7_SCENE_0
        );
        assert_eq!(
            first(Rng::derive(7, Stream::SynthScans { sequence: 0 }, 1)),
            KAT_DERIVE_7_SCANS0_1
        );
        assert_eq!(
            first(Rng::derive(1205, Stream::MixPick, 3)),
            KAT_DERIVE_1205_PICK_3
        );
        assert_eq!(
            first(Rng::derive(1205, Stream::MixPair, 0)),
            KAT_DERIVE_1205_PAIR_0
        );
        assert_eq!(
            first(Rng::derive(0, Stream::SplitGrowth, 2)),
            KAT_DERIVE_0_GROWTH_2
        );
        assert_eq!(
            first(Rng::derive(7, Stream::SynthCategoryTokens, 17)),
            KAT_DERIVE_7_CAT_17
        );
        assert_eq!(
            first(Rng::derive(7, Stream::SynthTableTokens, 0)),
            KAT_DERIVE_7_TABLES_0
        );
        // the derived helpers on a pinned generator
        let mut r = Rng::new(42);
        assert_eq!(r.below(1000), KAT_BELOW_42);
        assert_eq!(r.f64().to_bits(), KAT_F64_42);
        // ln and cos come from the platform's libm: equal to within an ulp or two, not bit for bit
        assert!((r.normal() - 0.7816920450573489).abs() < 1e-15);
        assert_eq!(Rng::new(42).token(), KAT_TOKEN_42);
        let mut v: Vec<u32> = (0..10).collect();
        Rng::new(42).shuffle(&mut v);
        assert_eq!(v, KAT_SHUFFLE_42);
    }
}
