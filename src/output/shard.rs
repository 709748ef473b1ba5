//! Shards: one share of a command's work, for N copies started by a job array. `--shard I/N`
//! names the share; `--shard auto` reads it from the scheduler that started the process (a Slurm
//! job array, or a Kubernetes Indexed Job). Items are dealt in one fixed order, whatever the file
//! system lists first: sorted by id, then round robin (the k-th id in that order goes to shard
//! k mod N), so the union of the N shards is the whole set, each item exactly once.

use std::fmt;

/// Shard `index` of `count` (0 ≤ index < count).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Shard {
    /// this shard's index I, 0-based
    pub index: usize,
    /// the number of shards N
    pub count: usize,
}

/// Shard I of N as a shard's run records it in its files (a cache manifest, a mix record, a
/// stats summary): `{"index": I, "count": N}` and, where the run deals scans, what it dealt
/// (`dealt`), read back unchecked.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ShardRecord {
    /// the shard's index I
    pub index: usize,
    /// the shard count N
    pub count: usize,
    /// the scans the run dealt among its N shards ([`Dealt::of`]); shards that record other
    /// values were run on other selections or another state of the dataset, and do not merge
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dealt: Option<Dealt>,
}

/// What a run deals among its shards: the number of items and a hash of their ids (the first 8
/// bytes of the sha256 of the ids, sorted, one per line, as a big-endian integer).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Dealt {
    /// the items dealt among all shards
    pub items: usize,
    /// the hash of their ids
    pub ids_hash: u64,
}

impl Dealt {
    /// What dealing `ids` among the shards deals.
    pub fn of<S: AsRef<str>>(ids: &[S]) -> Dealt {
        use sha2::Digest;
        let mut sorted: Vec<&str> = ids.iter().map(AsRef::as_ref).collect();
        sorted.sort_unstable();
        let mut h = sha2::Sha256::new();
        for id in &sorted {
            h.update(id.as_bytes());
            h.update(b"\n");
        }
        let d = h.finalize();
        let mut first = [0u8; 8];
        first.copy_from_slice(&d[..8]);
        Dealt {
            items: sorted.len(),
            ids_hash: u64::from_be_bytes(first),
        }
    }
}

impl ShardRecord {
    /// The shard recorded (as read: not checked to be one of 0…N−1).
    pub fn shard(self) -> Shard {
        Shard {
            index: self.index,
            count: self.count,
        }
    }
}

impl From<Shard> for ShardRecord {
    fn from(s: Shard) -> Self {
        ShardRecord {
            index: s.index,
            count: s.count,
            dealt: None,
        }
    }
}

impl ShardRecord {
    /// Shard `s` of a run that dealt `dealt`.
    pub fn dealing(s: Shard, dealt: Dealt) -> Self {
        ShardRecord {
            dealt: Some(dealt),
            ..s.into()
        }
    }
}

/// The environment variables `--shard auto` reads, in the order it tries them.
pub const SLURM_VARS: [&str; 3] = [
    "SLURM_ARRAY_TASK_ID",
    "SLURM_ARRAY_TASK_MIN",
    "SLURM_ARRAY_TASK_COUNT",
];
/// A Kubernetes Indexed Job's index, and the shard count lasermix asks for beside it (the Job's
/// `completions`, which Kubernetes does not expose to the pod).
pub const K8S_VARS: [&str; 2] = ["JOB_COMPLETION_INDEX", "LASERMIX_SHARDS"];

/// Why a shard could not be named.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ShardError {
    /// the text is neither `I/N` with integers 0 ≤ I < N nor `auto`
    #[error("expected I/N with 0 <= I < N, or auto")]
    Syntax,
    /// `--shard auto` found no valid shard in the scheduler's environment (its text says why)
    #[error("the shard from the scheduler: {0}")]
    Auto(String),
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl Shard {
    /// Parses `I/N`; `auto` is resolved by [`Shard::from_env`] with `env`.
    pub fn parse(s: &str, env: impl Fn(&str) -> Option<String>) -> Result<Shard, ShardError> {
        if s.trim() == "auto" {
            return Shard::from_env(env);
        }
        let (i, n) = s.split_once('/').ok_or(ShardError::Syntax)?;
        let index = i.trim().parse::<usize>().map_err(|_| ShardError::Syntax)?;
        let count = n.trim().parse::<usize>().map_err(|_| ShardError::Syntax)?;
        Shard::new(index, count).ok_or(ShardError::Syntax)
    }

    /// Shard `index` of `count`; None unless `index < count`.
    pub fn new(index: usize, count: usize) -> Option<Shard> {
        (index < count).then_some(Shard { index, count })
    }

    /// The shard of this process under a Slurm job array (I = SLURM_ARRAY_TASK_ID −
    /// SLURM_ARRAY_TASK_MIN, N = SLURM_ARRAY_TASK_COUNT; so `--array=1-8` works as well as `0-7`)
    /// or a Kubernetes Indexed Job (I = JOB_COMPLETION_INDEX, N = LASERMIX_SHARDS). A stepped
    /// array (`--array=0-15:2`) leaves gaps and is refused. Under Slurm with LASERMIX_SHARDS set,
    /// I = SLURM_ARRAY_TASK_ID and N = LASERMIX_SHARDS: that reruns chosen shards of a set
    /// (`sbatch --array=5,9 --export=ALL,LASERMIX_SHARDS=16 …`).
    pub fn from_env(env: impl Fn(&str) -> Option<String>) -> Result<Shard, ShardError> {
        let num = |name: &str| -> Result<Option<usize>, ShardError> {
            match env(name) {
                None => Ok(None),
                Some(v) => v.trim().parse::<usize>().map(Some).map_err(|_| {
                    ShardError::Auto(format!("{name}={v:?} is not a non-negative integer"))
                }),
            }
        };
        // both engines' variables: which one placed this process cannot be told, so neither wins
        if let (Some(id), Some(index)) = (env(SLURM_VARS[0]), env(K8S_VARS[0])) {
            return Err(ShardError::Auto(format!(
                "both {}={id:?} (a Slurm job array) and {}={index:?} (a Kubernetes Indexed Job) are set: unset the one that does not place this process",
                SLURM_VARS[0], K8S_VARS[0]
            )));
        }
        if let Some(id) = num(SLURM_VARS[0])? {
            // a rerun of some tasks (`--array=5,9`) names N itself: the task ids are the shards
            if let Some(count) = num(K8S_VARS[1])? {
                return Shard::new(id, count).ok_or_else(|| {
                    ShardError::Auto(format!(
                        "{}={id} is not below {}={count}",
                        SLURM_VARS[0], K8S_VARS[1]
                    ))
                });
            }
            let (Some(min), Some(count)) = (num(SLURM_VARS[1])?, num(SLURM_VARS[2])?) else {
                return Err(ShardError::Auto(format!(
                    "{} is set but {} or {} is not (is this a Slurm job array?)",
                    SLURM_VARS[0], SLURM_VARS[1], SLURM_VARS[2]
                )));
            };
            let index = id.checked_sub(min).ok_or_else(|| {
                ShardError::Auto(format!(
                    "{}={id} is below {}={min}",
                    SLURM_VARS[0], SLURM_VARS[1]
                ))
            })?;
            if let Some(max) = num("SLURM_ARRAY_TASK_MAX")? {
                if max.checked_sub(min).map(|d| d + 1) != Some(count) {
                    return Err(ShardError::Auto(format!(
                        "the array {min}-{max} has {count} tasks: use a contiguous array A-B without a step or a task list, so that task ids {min}…{max} are the shards"
                    )));
                }
            }
            return Shard::new(index, count).ok_or_else(|| {
                ShardError::Auto(format!(
                    "task {id} − {min} = {index} is not below SLURM_ARRAY_TASK_COUNT={count}"
                ))
            });
        }
        if let Some(index) = num(K8S_VARS[0])? {
            let count = num(K8S_VARS[1])?.ok_or_else(|| {
                ShardError::Auto(format!(
                    "{} is set but {} is not: set it to the Job's completions",
                    K8S_VARS[0], K8S_VARS[1]
                ))
            })?;
            return Shard::new(index, count).ok_or_else(|| {
                ShardError::Auto(format!(
                    "{}={index} is not below {}={count}",
                    K8S_VARS[0], K8S_VARS[1]
                ))
            });
        }
        Err(ShardError::Auto(format!(
            "none of {} (a Slurm job array) or {} with {} (a Kubernetes Indexed Job) is set",
            SLURM_VARS.join(", "),
            K8S_VARS[0],
            K8S_VARS[1]
        )))
    }

    /// The positions in `ids` this shard takes, in the order of `ids`: the ids are sorted, the
    /// k-th in sorted order goes to shard k mod N.
    pub fn deal<S: AsRef<str>>(&self, ids: &[S]) -> Vec<usize> {
        let mut order: Vec<usize> = (0..ids.len()).collect();
        order.sort_by(|&a, &b| ids[a].as_ref().cmp(ids[b].as_ref()));
        let mut mine: Vec<usize> = order
            .into_iter()
            .enumerate()
            .filter(|(k, _)| k % self.count == self.index)
            .map(|(_, p)| p)
            .collect();
        mine.sort_unstable();
        mine
    }

    /// Whether item `k` of a numbered sequence (e.g. pair k of a pairs file) is this shard's.
    pub fn takes(&self, k: usize) -> bool {
        k % self.count == self.index
    }
}

/// The file name shard `s` of a sharded output writes: `STEM.shard-I-of-N.EXT` (e.g.
/// `manifest.shard-3-of-16.json`): per-shard names, so shards share one folder, on one host or many.
pub fn file_name(stem: &str, s: Shard, ext: &str) -> String {
    format!("{stem}.shard-{}-of-{}.{ext}", s.index, s.count)
}

/// `STEM.shard-I-of-N.EXT` → (I, N): the shard a file name of [`file_name`]'s form names.
pub fn parse_file_name(name: &str, stem: &str, ext: &str) -> Option<(usize, usize)> {
    let rest = name
        .strip_prefix(&format!("{stem}.shard-"))?
        .strip_suffix(&format!(".{ext}"))?;
    let (i, n) = rest.split_once("-of-")?;
    Some((i.parse().ok()?, n.parse().ok()?))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn env(vars: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let m: HashMap<String, String> = vars
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        move |k| m.get(k).cloned()
    }

    #[test]
    fn fixed_shards_parse_and_bad_ones_are_refused() {
        let none = env(&[]);
        assert_eq!(Shard::parse("1/2", &none), Ok(Shard { index: 1, count: 2 }));
        for bad in ["2/2", "0/0", "1", "a/2", "-1/2", "1/2/3", ""] {
            assert_eq!(Shard::parse(bad, &none), Err(ShardError::Syntax), "{bad}");
        }
    }

    #[test]
    fn both_engines_set_is_refused_naming_both() {
        let e = env(&[
            ("SLURM_ARRAY_TASK_ID", "1"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
            ("JOB_COMPLETION_INDEX", "3"),
            ("LASERMIX_SHARDS", "4"),
        ]);
        // before: Slurm silently won (shard 1/4)
        assert!(matches!(Shard::parse("auto", e),
            Err(ShardError::Auto(m)) if m.contains("SLURM_ARRAY_TASK_ID=\"1\"") && m.contains("JOB_COMPLETION_INDEX=\"3\"")));
    }

    #[test]
    fn auto_reads_slurm_arrays_from_any_start() {
        let e = env(&[
            ("SLURM_ARRAY_TASK_ID", "7"),
            ("SLURM_ARRAY_TASK_MIN", "5"),
            ("SLURM_ARRAY_TASK_MAX", "8"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ]);
        assert_eq!(Shard::parse("auto", e), Ok(Shard { index: 2, count: 4 }));
        // --array=0-6:2 has 4 tasks but ids 0,2,4,6: refused, not silently gappy
        let stepped = env(&[
            ("SLURM_ARRAY_TASK_ID", "2"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
            ("SLURM_ARRAY_TASK_MAX", "6"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ]);
        assert!(
            matches!(Shard::parse("auto", stepped), Err(ShardError::Auto(m)) if m.contains("contiguous"))
        );
        // rerunning shards 5 and 9 of 16: the task id is the shard
        let rerun = env(&[
            ("SLURM_ARRAY_TASK_ID", "9"),
            ("SLURM_ARRAY_TASK_MIN", "5"),
            ("SLURM_ARRAY_TASK_MAX", "9"),
            ("SLURM_ARRAY_TASK_COUNT", "2"),
            ("LASERMIX_SHARDS", "16"),
        ]);
        assert_eq!(
            Shard::parse("auto", rerun),
            Ok(Shard {
                index: 9,
                count: 16
            })
        );
        let partial = env(&[("SLURM_ARRAY_TASK_ID", "2")]);
        assert!(
            matches!(Shard::parse("auto", partial), Err(ShardError::Auto(m)) if m.contains("SLURM_ARRAY_TASK_MIN"))
        );
    }

    #[test]
    fn auto_reads_kubernetes_indexed_jobs() {
        let e = env(&[("JOB_COMPLETION_INDEX", "3"), ("LASERMIX_SHARDS", "5")]);
        assert_eq!(Shard::parse("auto", e), Ok(Shard { index: 3, count: 5 }));
        let no_count = env(&[("JOB_COMPLETION_INDEX", "3")]);
        assert!(
            matches!(Shard::parse("auto", no_count), Err(ShardError::Auto(m)) if m.contains("LASERMIX_SHARDS"))
        );
        let over = env(&[("JOB_COMPLETION_INDEX", "5"), ("LASERMIX_SHARDS", "5")]);
        assert!(Shard::parse("auto", over).is_err());
    }

    #[test]
    fn auto_without_a_scheduler_names_the_variables() {
        let Err(ShardError::Auto(m)) = Shard::parse("auto", env(&[])) else {
            panic!("auto resolved without variables");
        };
        for v in SLURM_VARS.iter().chain(K8S_VARS.iter()) {
            assert!(m.contains(v), "{m}");
        }
    }

    #[test]
    fn shards_partition_any_listing_order_the_same_way() {
        let ids = [
            "00/000003",
            "00/000001",
            "01/000000",
            "00/000002",
            "00/000000",
        ];
        let mut reversed = ids;
        reversed.reverse();
        for n in 1..=6 {
            let mut all = Vec::new();
            for i in 0..n {
                let s = Shard { index: i, count: n };
                let a: Vec<&str> = s.deal(&ids).into_iter().map(|p| ids[p]).collect();
                let mut b: Vec<&str> = s.deal(&reversed).into_iter().map(|p| reversed[p]).collect();
                let mut a_sorted = a.clone();
                a_sorted.sort();
                b.sort();
                assert_eq!(a_sorted, b, "shard {s} depends on the listing order");
                all.extend(a);
            }
            all.sort();
            let mut want = ids.to_vec();
            want.sort();
            assert_eq!(all, want, "{n} shards are not the whole set exactly once");
        }
        // round robin over sorted ids: shard 0 of 2 takes the 1st, 3rd, 5th id in sorted order
        let s = Shard { index: 0, count: 2 };
        let got: Vec<&str> = s.deal(&ids).into_iter().map(|p| ids[p]).collect();
        assert_eq!(got, vec!["01/000000", "00/000002", "00/000000"]);
    }
}
